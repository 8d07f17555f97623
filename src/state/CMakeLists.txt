# What the runtime writes and the Modbus server (and later HTTP) read.
sphered_add_layer(state
  SOURCES status.cpp
  DEPENDS common)
