// modbus.* keys: defaults, every key, and a ConfigError naming key/value/rule
// for every bad value.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>

#include "sphered/config_section.hpp"
#include "modbus/modbus_config.hpp"

using namespace sphered;

namespace {

ModbusConfig parse(const std::string& yaml) {
  YAML::Node root = YAML::Load(yaml);
  ConfigSection s(root["modbus"], "modbus");
  return parse_modbus_config(s);
}

sockaddr_in v4(const char* a) {
  sockaddr_in s{};
  s.sin_family = AF_INET;
  inet_pton(AF_INET, a, &s.sin_addr);
  return s;
}

sockaddr_in6 v6(const char* a) {
  sockaddr_in6 s{};
  s.sin6_family = AF_INET6;
  inet_pton(AF_INET6, a, &s.sin6_addr);
  return s;
}

const sockaddr* sa(const sockaddr_in& s) { return reinterpret_cast<const sockaddr*>(&s); }
const sockaddr* sa(const sockaddr_in6& s) { return reinterpret_cast<const sockaddr*>(&s); }

TEST(ModbusConfig, Defaults) {
  const ModbusConfig m = parse("modbus: {}");
  EXPECT_FALSE(m.enabled);
  EXPECT_EQ(m.listen, "127.0.0.1");
  EXPECT_EQ(m.port, 1502);
  EXPECT_EQ(m.max_clients, 8);
  EXPECT_TRUE(m.allow.empty());
  EXPECT_FALSE(m.write_allow.has_value());
  EXPECT_EQ(m.float_word_order, FloatWordOrder::abcd);
  EXPECT_EQ(m.result_queue_depth, 16);
  EXPECT_EQ(m.unit_id, -1);
  const auto pairs = m.effective_distance_pairs();
  ASSERT_EQ(pairs.size(), 7u);
  EXPECT_EQ(pairs[0], std::make_pair(0, 1));
  EXPECT_EQ(pairs[6], std::make_pair(6, 7));
  // write_allow unset: loopback only (a host on the cell network must be named).
  EXPECT_FALSE(m.may_write(sa(v4("192.0.2.1"))));
  EXPECT_TRUE(m.may_write(sa(v4("127.0.0.1"))));
  EXPECT_TRUE(m.may_write(sa(v4("127.1.2.3"))));
}

TEST(ModbusConfig, EveryKey) {
  const ModbusConfig m = parse(R"(
modbus:
  enabled: true
  listen: "::"
  port: 5020
  max_clients: 3
  allow: [127.0.0.0/8, "10.1.0.0/16"]
  write_allow: 127.0.0.1
  float_word_order: CDAB
  plc_watchdog_ms: 1500
  result_queue_depth: 32
  idle_timeout_ms: 0
  request_timeout_ms: 300
  max_requests_per_s: 50
  distance_pairs: [[0, 2], [1, 3]]
  unit_id: 7
)");
  EXPECT_TRUE(m.enabled);
  EXPECT_EQ(m.listen, "::");
  EXPECT_EQ(m.port, 5020);
  EXPECT_EQ(m.max_clients, 3);
  ASSERT_EQ(m.allow.size(), 2u);
  EXPECT_EQ(m.allow[1].prefix, 16);
  ASSERT_TRUE(m.write_allow.has_value());
  EXPECT_EQ(m.float_word_order, FloatWordOrder::cdab);
  EXPECT_EQ(m.plc_watchdog_ms, 1500);
  EXPECT_EQ(m.result_queue_depth, 32);
  EXPECT_EQ(m.idle_timeout_ms, 0);
  EXPECT_EQ(m.request_timeout_ms, 300);
  EXPECT_EQ(m.max_requests_per_s, 50);
  ASSERT_EQ(m.effective_distance_pairs().size(), 2u);
  EXPECT_EQ(m.effective_distance_pairs()[1], std::make_pair(1, 3));
  EXPECT_EQ(m.unit_id, 7);
  EXPECT_TRUE(m.may_write(sa(v4("127.0.0.1"))));
  EXPECT_FALSE(m.may_write(sa(v4("127.0.0.2"))));
  EXPECT_TRUE(network_list_allows(m.allow, sa(v4("10.1.200.3"))));
  EXPECT_FALSE(network_list_allows(m.allow, sa(v4("10.2.0.1"))));
  EXPECT_TRUE(network_list_allows(m.allow, sa(v6("::ffff:10.1.2.3")))) << "IPv4-mapped peers match IPv4 networks";
  EXPECT_EQ(parse("modbus: {unit_id: any}").unit_id, -1);
}

TEST(ModbusConfig, EmptyWriteAllowMeansReadOnlyForEveryone) {
  const ModbusConfig m = parse("modbus: {write_allow: []}");
  EXPECT_FALSE(m.may_write(sa(v4("127.0.0.1"))));
}

TEST(ModbusConfig, Networks) {
  auto n = parse_ip_network("192.168.10.77/24");
  ASSERT_TRUE(n);
  EXPECT_TRUE(n->contains(sa(v4("192.168.10.1"))));
  EXPECT_FALSE(n->contains(sa(v4("192.168.11.1"))));
  EXPECT_FALSE(n->contains(sa(v6("fe80::1"))));
  auto z = parse_ip_network("0.0.0.0/0");
  ASSERT_TRUE(z);
  EXPECT_TRUE(z->contains(sa(v4("203.0.113.9"))));
  auto six = parse_ip_network("fd00:1::/32");
  ASSERT_TRUE(six);
  EXPECT_TRUE(six->contains(sa(v6("fd00:1:ffff::5"))));
  EXPECT_FALSE(six->contains(sa(v6("fd00:2::5"))));
  auto host = parse_ip_network("10.0.0.5/31");
  ASSERT_TRUE(host);
  EXPECT_TRUE(host->contains(sa(v4("10.0.0.4"))));
  EXPECT_FALSE(host->contains(sa(v4("10.0.0.6"))));
  for (const char* bad :
       {"", "10.0.0.1/33", "10.0.0.1/", "10.0.0.1/-1", "10.0.0/8", "host.example", "::1/129", "1.2.3.4/8x"})
    EXPECT_FALSE(parse_ip_network(bad)) << bad;
}

struct BadCase {
  const char* yaml;
  const char* key;
};

TEST(ModbusConfig, BadValuesNameKeyValueAndRule) {
  const BadCase cases[] = {
      {"modbus: {listen: localhost}", "modbus.listen"},
      {"modbus: {port: 0}", "modbus.port"},
      {"modbus: {port: 70000}", "modbus.port"},
      {"modbus: {max_clients: 0}", "modbus.max_clients"},
      {"modbus: {allow: [10.0.0.0/40]}", "modbus.allow"},
      {"modbus: {allow: {a: 1}}", "modbus.allow"},
      {"modbus: {write_allow: [nobody]}", "modbus.write_allow"},
      {"modbus: {float_word_order: BADC}", "modbus.float_word_order"},
      {"modbus: {plc_watchdog_ms: -1}", "modbus.plc_watchdog_ms"},
      {"modbus: {result_queue_depth: 7}", "modbus.result_queue_depth"},
      {"modbus: {idle_timeout_ms: -5}", "modbus.idle_timeout_ms"},
      {"modbus: {request_timeout_ms: 0}", "modbus.request_timeout_ms"},
      {"modbus: {max_requests_per_s: 0}", "modbus.max_requests_per_s"},
      {"modbus: {distance_pairs: [[0, 0]]}", "modbus.distance_pairs"},
      {"modbus: {distance_pairs: [[0, 8]]}", "modbus.distance_pairs"},
      {"modbus: {distance_pairs: [[0]]}", "modbus.distance_pairs"},
      {"modbus: {distance_pairs: 3}", "modbus.distance_pairs"},
      {"modbus: {distance_pairs: [[0,1],[0,1],[0,1],[0,1],[0,1],[0,1],[0,1],[0,1],[0,1]]}", "modbus.distance_pairs"},
      {"modbus: {unit_id: 256}", "modbus.unit_id"},
      {"modbus: {unit_id: some}", "modbus.unit_id"},
      {"modbus: {enabled: maybe}", "modbus.enabled"},
      {"modbus: {colour: blue}", "modbus.colour"},
  };
  for (const auto& c : cases) {
    try {
      parse(c.yaml);
      ADD_FAILURE() << "accepted: " << c.yaml;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), c.key) << c.yaml << " -> " << e.what();
      EXPECT_FALSE(e.rule().empty()) << c.yaml;
      EXPECT_FALSE(e.value().empty()) << c.yaml;
    }
  }
}

}  // namespace

namespace {

// An allow entry written as an IPv4-mapped IPv6 address means that IPv4
// network: it matches the IPv4 peer and the same peer seen on a dual-stack
// socket (::ffff:127.0.0.1), and nothing else.
TEST(ModbusConfig, Ipv4MappedAllowEntriesMatchIpv4Peers) {
  const auto n = parse_ip_network("::ffff:127.0.0.1/128");
  ASSERT_TRUE(n);
  EXPECT_TRUE(n->contains(sa(v4("127.0.0.1"))));
  EXPECT_TRUE(n->contains(sa(v6("::ffff:127.0.0.1"))));
  EXPECT_FALSE(n->contains(sa(v4("127.0.0.2"))));
  EXPECT_FALSE(n->contains(sa(v6("::1"))));
  const auto net = parse_ip_network("::ffff:10.1.0.0/112");
  ASSERT_TRUE(net);
  EXPECT_TRUE(net->contains(sa(v4("10.1.200.3"))));
  EXPECT_FALSE(net->contains(sa(v4("10.2.0.1"))));
}

}  // namespace
