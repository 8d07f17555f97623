#include "sphered/modbus/modbus_config.hpp"

#include "sphered/config_reader.hpp"

namespace sphered {

ModbusConfig parse_modbus_config(ConfigSection& s) {
  ModbusConfig m;
  m.enabled = s.boolean("enabled", m.enabled);
  m.listen = s.string("listen", m.listen);
  m.port = static_cast<int>(s.integer("port", m.port, 1, 65535));
  s.finish();
  return m;
}

}  // namespace sphered
