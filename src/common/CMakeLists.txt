target_sources(sphered_core PRIVATE frame.cpp camera_model.cpp)
