# The applications: the aggregate Config, the live daemon, the offline replay.
sphered_add_layer(app
  SOURCES config.cpp daemon.cpp replay.cpp
  DEPENDS runtime modbus capture measure io state common)
