# The live runtime: frame hand-off, counters, sd_notify. It sees FrameSource
# only through its interface (include/sphered/capture) and the measurement
# only as a function: the application wires both in.
set(_notify_libs)
if(SPHERED_WITH_SYSTEMD)
  set(_notify_libs PkgConfig::SYSTEMD)
endif()
sphered_add_layer(runtime
  SOURCES stats.cpp notify.cpp runtime.cpp
  DEPENDS io state common
  PRIVATE_LIBS ${_notify_libs})
if(SPHERED_WITH_SYSTEMD)
  set_property(SOURCE notify.cpp APPEND PROPERTY COMPILE_DEFINITIONS SPHERED_HAVE_SYSTEMD=1)
endif()
