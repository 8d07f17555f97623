# The capture layer: camera.* config, the backend registry and one folder per
# backend, each owning its config keys and parser. Backend-private headers live
# beside their sources.
set(_capture_sources
  camera_config.cpp hardware_keys.cpp frame_source.cpp
  aravis/aravis_config.cpp   # always: an aravis config is validated even without the backend
  v4l2/v4l2_config.cpp
  sim/sim_config.cpp sim/sim_source.cpp
  folder/folder_config.cpp folder/folder_source.cpp)
set(_capture_libs)  # frames come through io/image_decode.hpp, not imgcodecs
set(_capture_defs)

include(CheckIncludeFileCXX)
if(SPHERED_WITH_V4L2)
  check_include_file_cxx(linux/videodev2.h SPHERED_HAVE_VIDEODEV2_H)
endif()
if(SPHERED_WITH_V4L2 AND SPHERED_HAVE_VIDEODEV2_H)
  list(APPEND _capture_sources v4l2/v4l2_io.cpp v4l2/v4l2_source.cpp)
  list(APPEND _capture_defs SPHERED_HAVE_V4L2=1)
  set(SPHERED_HAVE_V4L2 ON CACHE INTERNAL "V4L2 backend compiled in")
else()
  set(SPHERED_HAVE_V4L2 OFF CACHE INTERNAL "V4L2 backend compiled in")
endif()
if(SPHERED_WITH_ARAVIS)
  list(APPEND _capture_sources aravis/aravis_source.cpp aravis/buffer_status.cpp aravis/frame_id.cpp)
  list(APPEND _capture_libs PkgConfig::ARAVIS)
  list(APPEND _capture_defs SPHERED_HAVE_ARAVIS=1)
endif()

sphered_add_layer(capture
  SOURCES ${_capture_sources}
  DEPENDS sim io common
  PRIVATE_LIBS ${_capture_libs})
# The registry (frame_source.cpp) and the tests test these to know a backend is in.
target_compile_definitions(sphered_capture PUBLIC ${_capture_defs})
