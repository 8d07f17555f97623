#pragma once
// modbus.* keys. Each field's comment names its config key. Parsed once at
// start-up by parse_modbus_config(); every bad value throws ConfigError
// naming the key, the value and the rule (see docs/modbus.md, "Configuration").
#include <array>

#include "sphered/enum_names.hpp"
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sphered/ip_network.hpp"

namespace sphered {
class ConfigSection;

enum class FloatWordOrder : std::uint8_t {
  abcd = 0,  // high word first (big-endian float, the Modbus convention)
  cdab = 1,  // low word first ("word swapped")
};
// modbus.float_word_order
inline constexpr EnumTable<FloatWordOrder, 2> kFloatWordOrderNames{
    {{FloatWordOrder::abcd, "ABCD"}, {FloatWordOrder::cdab, "CDAB"}}};

struct ModbusConfig {
  bool enabled = false;              // modbus.enabled
  std::string listen = "127.0.0.1";  // modbus.listen: IPv4 or IPv6 address to bind
  int port = 1502;                   // modbus.port: 1..65535 (0 = ephemeral, only for in-process tests)
  int max_clients = 8;               // modbus.max_clients: concurrent connections; further ones are closed at accept
  std::vector<IpNetwork> allow;      // modbus.allow: client networks; empty = everyone
  std::optional<std::vector<IpNetwork>>
      write_allow;  // modbus.write_allow: clients that may write; unset = loopback only
  FloatWordOrder float_word_order = FloatWordOrder::abcd;  // modbus.float_word_order: ABCD | CDAB
  int plc_watchdog_ms = 0;        // modbus.plc_watchdog_ms: PLC heartbeat (holding 2) timeout; 0 = off
  int result_queue_depth = 16;    // modbus.result_queue_depth: buffered-results queue, >= 8
  int idle_timeout_ms = 60000;    // modbus.idle_timeout_ms: close a connection without requests; 0 = never
  int request_timeout_ms = 2000;  // modbus.request_timeout_ms: close if a started request is not complete in time
  int max_requests_per_s = 2000;  // modbus.max_requests_per_s: per connection; excess requests wait (backpressure)
  std::vector<std::pair<int, int>>
      distance_pairs;  // modbus.distance_pairs: [[a,b],...] <= 8; empty = 0-1, 1-2, ..., 6-7
  int unit_id = -1;    // modbus.unit_id: "any" (-1, default) or 0..255; other ids get exception 0x0B
  // modbus.result_max_age_ms: continuous mode, a shown result older than this
  // is stale (status bit 12, result valid 0); 0 in the file = camera.frame_timeout_ms.
  int result_max_age_ms = 2000;

  // The pairs actually served in distance slots 0..7 (configured or default).
  std::vector<std::pair<int, int>> effective_distance_pairs() const;
  // Whether `peer` may write holding registers.
  bool may_write(const sockaddr* peer) const;
};

ModbusConfig parse_modbus_config(ConfigSection& modbus);

}  // namespace sphered
