#pragma once
// Client allow-lists shared by the network servers (modbus.allow,
// modbus.write_allow, http.allow): one parser and one matcher, so every server
// reads CIDR text and matches peers the same way. Pure functions, any thread.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

struct sockaddr;

namespace sphered {
class ConfigSection;

// An IPv4 or IPv6 network in CIDR notation ("10.1.2.0/24", "::1/128"; a bare
// address means a single host). IPv4-mapped IPv6 peers ("::ffff:10.1.2.3")
// match IPv4 networks.
struct IpNetwork {
  bool v6 = false;
  std::array<std::uint8_t, 16> addr{};  // network bytes (4 used for IPv4), host bits zeroed
  int prefix = 0;                       // 0..32 (IPv4) or 0..128 (IPv6)
  std::string text;                     // as configured, for logs

  bool contains(const sockaddr* peer) const;
};
// nullopt if `text` is not an address or address/prefix.
std::optional<IpNetwork> parse_ip_network(const std::string& text);
// true if `list` is empty (= allow every client) or a network contains `peer`.
bool network_list_allows(const std::vector<IpNetwork>& list, const sockaddr* peer);
// 127.0.0.0/8 and ::1/128: who may write when modbus.write_allow is not set.
const std::vector<IpNetwork>& loopback_networks();
// The list under `key` of section `s` (absent = empty); a bad entry throws
// ConfigError naming the key, the value and the rule.
std::vector<IpNetwork> parse_ip_networks(ConfigSection& s, const std::string& key);

}  // namespace sphered
