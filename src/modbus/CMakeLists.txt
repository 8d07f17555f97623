# Modbus TCP: MBAP framing, sessions, the poll loop, the register map as data.
# (libmodbus is a test peer only: the server speaks the protocol itself.)
sphered_add_layer(modbus
  SOURCES modbus_config.cpp register_map.cpp register_image.cpp mbap.cpp plc_state.cpp server.cpp
  DEPENDS state common)
