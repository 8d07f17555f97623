sphered_add_test(test_modbus_state SOURCES test_plc_state.cpp test_modbus_config.cpp test_register_map.cpp test_mbap.cpp
  LAYERS modbus LABELS modbus TIMEOUT 60)
# libmodbus as the independent client of the real server.
sphered_add_test(test_modbus_server SOURCES test_server.cpp LAYERS modbus LIBS PkgConfig::MODBUS LABELS modbus TIMEOUT 120)
