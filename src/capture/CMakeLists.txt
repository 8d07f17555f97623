target_sources(sphered_core PRIVATE camera_config.cpp)
