# The applications: the aggregate Config, the live daemon, the offline replay.
sphered_add_layer(app
  SOURCES config.cpp daemon.cpp replay.cpp teach.cpp registration_capture.cpp frame_saver.cpp status_page.cpp
  DEPENDS runtime modbus http annotate capture measure registration io state common)
