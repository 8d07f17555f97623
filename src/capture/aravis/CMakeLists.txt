# Aravis 0.8 backend (GigE Vision / USB3 Vision). Included only when
# SPHERED_WITH_ARAVIS is on and aravis-0.8 was found (top-level CMakeLists).
target_sources(sphered_core PRIVATE
  aravis_source.cpp
  buffer_status.cpp
  frame_id.cpp)
target_link_libraries(sphered_core PRIVATE PkgConfig::ARAVIS)
# The registry (frame_source.cpp) and the tests test this to know the backend is in.
target_compile_definitions(sphered_core PUBLIC SPHERED_HAVE_ARAVIS=1)
