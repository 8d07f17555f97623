target_sources(sphered_core PRIVATE frame.cpp)
