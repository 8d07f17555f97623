target_sources(sphered_core PRIVATE modbus_config.cpp)
