# The read-only status page and metrics: beside modbus over state. cpp-httplib
# (Debian's libcpp-httplib-dev) speaks HTTP; this layer only routes and renders.
sphered_add_layer(http
  SOURCES http_config.cpp metrics.cpp server.cpp
  DEPENDS annotate state io common
  PRIVATE_LIBS PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
