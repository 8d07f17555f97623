target_sources(sphered_core PRIVATE
  modbus_config.cpp
  register_map.cpp
  register_image.cpp
  mbap.cpp
  plc_state.cpp
  server.cpp)
