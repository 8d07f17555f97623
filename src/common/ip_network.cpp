#include "sphered/ip_network.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <charconv>
#include <cstring>

#include "sphered/config_section.hpp"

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

const std::vector<IpNetwork>& loopback_networks() {
  static const std::vector<IpNetwork> kLoopback = {*parse_ip_network("127.0.0.0/8"), *parse_ip_network("::1/128")};
  return kLoopback;
}

std::vector<IpNetwork> parse_ip_networks(ConfigSection& s, const std::string& key) {
  std::vector<IpNetwork> out;
  for (const auto& t : s.strings(key, {})) {
    auto n = parse_ip_network(t);
    if (!n) s.fail(key, "'" + t + "'", "must be a list of IPv4/IPv6 addresses or networks (CIDR, e.g. 10.0.0.0/8)");
    out.push_back(*n);
  }
  return out;
}

}  // namespace sphered
