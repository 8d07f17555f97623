#include "modbus/modbus_config.hpp"

#include <arpa/inet.h>

#include "sphered/config_section.hpp"
#include "modbus/register_map.hpp"

namespace sphered {

std::vector<std::pair<int, int>> ModbusConfig::effective_distance_pairs() const {
  if (!distance_pairs.empty()) return distance_pairs;
  std::vector<std::pair<int, int>> d;
  for (int i = 0; i + 1 < modbus::kMaxSpheres; ++i) d.emplace_back(i, i + 1);
  return d;
}

bool ModbusConfig::may_write(const sockaddr* peer) const {
  // Unset: loopback only. Writes switch the camera offline or into trigger
  // mode, so a host on the cell network must be named to get them.
  if (!write_allow) return network_list_allows(loopback_networks(), peer);
  // An explicit empty write_allow means nobody may write.
  if (write_allow->empty()) return false;
  return network_list_allows(*write_allow, peer);
}

ModbusConfig parse_modbus_config(ConfigSection& s) {
  ModbusConfig m;
  m.enabled = s.boolean("enabled", m.enabled);
  m.listen = s.string("listen", m.listen);
  {
    std::array<std::uint8_t, 16> buf{};
    if (inet_pton(AF_INET, m.listen.c_str(), buf.data()) != 1 && inet_pton(AF_INET6, m.listen.c_str(), buf.data()) != 1)
      s.fail("listen", "'" + m.listen + "'", "must be an IPv4 or IPv6 address (e.g. 127.0.0.1, 0.0.0.0, ::)");
  }
  m.port = static_cast<int>(s.integer("port", m.port, 1, 65535));
  m.max_clients = static_cast<int>(s.integer("max_clients", m.max_clients, 1, 256));
  m.allow = parse_ip_networks(s, "allow");
  if (s.has("write_allow"))
    m.write_allow = parse_ip_networks(s, "write_allow");
  else
    s.raw("write_allow");  // an explicit null means "unset"
  m.float_word_order = s.choice("float_word_order", m.float_word_order, kFloatWordOrderNames);
  m.plc_watchdog_ms = static_cast<int>(s.integer("plc_watchdog_ms", m.plc_watchdog_ms, 0, 3600000));
  m.result_queue_depth = static_cast<int>(s.integer("result_queue_depth", m.result_queue_depth, 8, 4096));
  m.idle_timeout_ms = static_cast<int>(s.integer("idle_timeout_ms", m.idle_timeout_ms, 0, 86400000));
  m.request_timeout_ms = static_cast<int>(s.integer("request_timeout_ms", m.request_timeout_ms, 10, 60000));
  m.max_requests_per_s = static_cast<int>(s.integer("max_requests_per_s", m.max_requests_per_s, 1, 1000000));
  // 0 = follow camera.frame_timeout_ms (load_config fills it in).
  m.result_max_age_ms = static_cast<int>(s.integer("result_max_age_ms", 0, 0, 3600000));
  if (m.result_max_age_ms > 0 && m.result_max_age_ms < 10)
    s.fail("result_max_age_ms", std::to_string(m.result_max_age_ms),
           "must be 0 (camera.frame_timeout_ms) or in [10, 3600000]");
  if (m.result_max_age_ms == 0) m.result_max_age_ms = -1;

  if (YAML::Node n = s.raw("distance_pairs")) {
    const std::string rule = "must be a list of at most 8 pairs [a, b] of sphere indices 0..7 with a != b";
    if (!n.IsSequence() || n.size() > static_cast<std::size_t>(modbus::kMaxDistances))
      s.fail("distance_pairs", ConfigSection::render(n), rule);
    for (const auto& p : n) {
      int a = -1, b = -1;
      if (!p.IsSequence() || p.size() != 2 || !p[0].IsScalar() || !p[1].IsScalar() ||
          !YAML::convert<int>::decode(p[0], a) || !YAML::convert<int>::decode(p[1], b) || a < 0 || b < 0 ||
          a >= modbus::kMaxSpheres || b >= modbus::kMaxSpheres || a == b)
        s.fail("distance_pairs", ConfigSection::render(n), rule);
      m.distance_pairs.emplace_back(a, b);
    }
  }

  if (YAML::Node n = s.raw("unit_id")) {
    const std::string rule = "must be 'any' or an integer in [0, 255]";
    int v = -1;
    if (!n.IsScalar()) s.fail("unit_id", ConfigSection::render(n), rule);
    if (n.Scalar() == "any") {
      m.unit_id = -1;
    } else if (!YAML::convert<int>::decode(n, v) || v < 0 || v > 255) {
      s.fail("unit_id", ConfigSection::render(n), rule);
    } else {
      m.unit_id = v;
    }
  }
  s.finish();
  return m;
}

}  // namespace sphered
