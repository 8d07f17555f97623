target_sources(sphered_core PRIVATE config_reader.cpp config.cpp)
