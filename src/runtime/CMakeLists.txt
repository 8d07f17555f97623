# The live runtime: frame hand-off, counters, the daemon main loop, sd_notify.
target_sources(sphered_core PRIVATE
  status.cpp
  stats.cpp
  notify.cpp
  runtime.cpp
  daemon.cpp)
if(SPHERED_WITH_SYSTEMD)
  target_link_libraries(sphered_core PRIVATE PkgConfig::SYSTEMD)
  set_property(SOURCE notify.cpp TARGET_DIRECTORY sphered_core APPEND PROPERTY COMPILE_DEFINITIONS SPHERED_HAVE_SYSTEMD=1)
endif()
