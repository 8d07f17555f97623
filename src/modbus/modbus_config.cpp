#include "modbus/modbus_config.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <charconv>
#include <cstring>

#include "sphered/config_section.hpp"
#include "modbus/register_map.hpp"

namespace sphered {

namespace {

// 16-byte form of a peer: IPv4 (and IPv4-mapped IPv6) -> 4 bytes, v6 = false.
bool peer_bytes(const sockaddr* peer, std::array<std::uint8_t, 16>& out, bool& v6) {
  if (!peer) return false;
  if (peer->sa_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(peer);
    std::memcpy(out.data(), &a->sin_addr, 4);
    v6 = false;
    return true;
  }
  if (peer->sa_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(peer);
    const auto* b = reinterpret_cast<const std::uint8_t*>(&a->sin6_addr);
    static constexpr std::uint8_t kMapped[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff};
    if (std::memcmp(b, kMapped, 12) == 0) {
      std::memcpy(out.data(), b + 12, 4);
      v6 = false;
    } else {
      std::memcpy(out.data(), b, 16);
      v6 = true;
    }
    return true;
  }
  return false;
}

bool prefix_equal(const std::array<std::uint8_t, 16>& a, const std::array<std::uint8_t, 16>& b, int prefix) {
  int full = prefix / 8;
  if (std::memcmp(a.data(), b.data(), static_cast<std::size_t>(full)) != 0) return false;
  int rest = prefix % 8;
  if (rest == 0) return true;
  auto mask = static_cast<std::uint8_t>(0xFF << (8 - rest));
  return (a[static_cast<std::size_t>(full)] & mask) == (b[static_cast<std::size_t>(full)] & mask);
}

std::vector<IpNetwork> parse_networks(ConfigSection& s, const std::string& key) {
  std::vector<IpNetwork> out;
  for (const auto& t : s.strings(key, {})) {
    auto n = parse_ip_network(t);
    if (!n) s.fail(key, "'" + t + "'", "must be a list of IPv4/IPv6 addresses or networks (CIDR, e.g. 10.0.0.0/8)");
    out.push_back(*n);
  }
  return out;
}

}  // namespace

bool IpNetwork::contains(const sockaddr* peer) const {
  std::array<std::uint8_t, 16> b{};
  bool is_v6 = false;
  if (!peer_bytes(peer, b, is_v6) || is_v6 != v6) return false;
  return prefix_equal(b, addr, prefix);
}

std::optional<IpNetwork> parse_ip_network(const std::string& text) {
  IpNetwork n;
  n.text = text;
  std::string host = text;
  int prefix = -1;
  if (auto slash = text.find('/'); slash != std::string::npos) {
    host = text.substr(0, slash);
    const char* b = text.data() + slash + 1;
    const char* e = text.data() + text.size();
    auto [p, ec] = std::from_chars(b, e, prefix);
    if (ec != std::errc() || p != e || b == e || prefix < 0) return std::nullopt;
  }
  if (inet_pton(AF_INET, host.c_str(), n.addr.data()) == 1) {
    n.v6 = false;
    if (prefix < 0) prefix = 32;
    if (prefix > 32) return std::nullopt;
  } else if (inet_pton(AF_INET6, host.c_str(), n.addr.data()) == 1) {
    n.v6 = true;
    if (prefix < 0) prefix = 128;
    if (prefix > 128) return std::nullopt;
  } else {
    return std::nullopt;
  }
  // An IPv4-mapped entry (::ffff:127.0.0.1/128) means that IPv4 network:
  // peers are compared in IPv4 form (peer_bytes), so keep the entry as IPv4.
  static constexpr std::uint8_t kMappedPrefix[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff};
  if (n.v6 && prefix >= 96 && std::memcmp(n.addr.data(), kMappedPrefix, 12) == 0) {
    std::array<std::uint8_t, 16> v4{};
    std::memcpy(v4.data(), n.addr.data() + 12, 4);
    n.addr = v4;
    n.v6 = false;
    prefix -= 96;
  }
  n.prefix = prefix;
  // Zero the host bits so that equality tests only compare the network part.
  for (int bit = prefix; bit < 128; ++bit)
    n.addr[static_cast<std::size_t>(bit / 8)] &= static_cast<std::uint8_t>(~(0x80u >> (bit % 8)));
  return n;
}

bool network_list_allows(const std::vector<IpNetwork>& list, const sockaddr* peer) {
  if (list.empty()) return true;
  for (const auto& n : list)
    if (n.contains(peer)) return true;
  return false;
}

std::vector<std::pair<int, int>> ModbusConfig::effective_distance_pairs() const {
  if (!distance_pairs.empty()) return distance_pairs;
  std::vector<std::pair<int, int>> d;
  for (int i = 0; i + 1 < modbus::kMaxSpheres; ++i) d.emplace_back(i, i + 1);
  return d;
}

const std::vector<IpNetwork>& loopback_networks() {
  static const std::vector<IpNetwork> kLoopback = {*parse_ip_network("127.0.0.0/8"), *parse_ip_network("::1/128")};
  return kLoopback;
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
  m.allow = parse_networks(s, "allow");
  if (s.has("write_allow")) m.write_allow = parse_networks(s, "write_allow");
  else s.raw("write_allow");  // an explicit null means "unset"
  m.float_word_order = s.choice("float_word_order", m.float_word_order, kFloatWordOrderNames);
  m.plc_watchdog_ms = static_cast<int>(s.integer("plc_watchdog_ms", m.plc_watchdog_ms, 0, 3600000));
  m.result_queue_depth = static_cast<int>(s.integer("result_queue_depth", m.result_queue_depth, 8, 4096));
  m.idle_timeout_ms = static_cast<int>(s.integer("idle_timeout_ms", m.idle_timeout_ms, 0, 86400000));
  m.request_timeout_ms = static_cast<int>(s.integer("request_timeout_ms", m.request_timeout_ms, 10, 60000));
  m.max_requests_per_s = static_cast<int>(s.integer("max_requests_per_s", m.max_requests_per_s, 1, 1000000));
  // 0 = follow camera.frame_timeout_ms (load_config fills it in).
  m.result_max_age_ms = static_cast<int>(s.integer("result_max_age_ms", 0, 0, 3600000));
  if (m.result_max_age_ms > 0 && m.result_max_age_ms < 10)
    s.fail("result_max_age_ms", std::to_string(m.result_max_age_ms), "must be 0 (camera.frame_timeout_ms) or in [10, 3600000]");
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
