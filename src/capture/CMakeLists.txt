target_sources(sphered_core PRIVATE camera_config.cpp)
if(SPHERED_WITH_ARAVIS)
  add_subdirectory(aravis)
endif()
