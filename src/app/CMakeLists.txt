# The applications: the aggregate Config, the live daemon, the offline replay.
sphered_add_layer(app
  SOURCES config.cpp daemon.cpp replay.cpp teach.cpp registration_capture.cpp
  DEPENDS runtime modbus capture measure registration io state common
  PRIVATE_LIBS opencv_imgcodecs)
