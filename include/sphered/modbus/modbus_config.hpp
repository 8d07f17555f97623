#pragma once
// modbus.* keys. Each field's comment names its config key.
#include <cstdint>
#include <string>
#include <vector>

namespace sphered {
class ConfigSection;

struct ModbusConfig {
  bool enabled = false;             // modbus.enabled
  std::string listen = "127.0.0.1"; // modbus.listen
  int port = 1502;                  // modbus.port
};

ModbusConfig parse_modbus_config(ConfigSection& modbus);

}  // namespace sphered
