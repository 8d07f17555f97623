# The capture layer: camera.* config, the backend registry and one folder per
# backend. Backend-private headers live beside their sources (src/ is on the
# core's private include path; the capture tests add it too).
target_include_directories(sphered_core PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_sources(sphered_core PRIVATE
  camera_config.cpp
  frame_source.cpp
  sim/sim_source.cpp
  folder/folder_source.cpp)

if(SPHERED_WITH_V4L2 AND EXISTS /usr/include/linux/videodev2.h)
  target_sources(sphered_core PRIVATE v4l2/v4l2_io.cpp v4l2/v4l2_source.cpp)
  target_compile_definitions(sphered_core PRIVATE SPHERED_HAVE_V4L2=1)
  set(SPHERED_HAVE_V4L2 ON CACHE INTERNAL "V4L2 backend compiled in")
else()
  set(SPHERED_HAVE_V4L2 OFF CACHE INTERNAL "V4L2 backend compiled in")
endif()
if(SPHERED_WITH_ARAVIS)
  add_subdirectory(aravis)
endif()
