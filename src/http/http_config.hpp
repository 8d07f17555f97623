#pragma once
// http.* keys (README "Status page"). Parsed once at start-up; a bad value
// throws ConfigError naming the key, the value and the rule.
#include <string>
#include <vector>

#include "sphered/ip_network.hpp"

namespace sphered {
class ConfigSection;

struct HttpConfig {
  bool enabled = false;  // http.enabled
  // http.listen: address to bind. Loopback by default: the page shows the
  // cell's images and configuration and has no authentication; reach it from
  // elsewhere through an ssh tunnel (README), or bind wider with http.allow.
  std::string listen = "127.0.0.1";
  int port = 8080;               // http.port: 1..65535 (0 = ephemeral, in-process tests only)
  std::vector<IpNetwork> allow;  // http.allow: client networks (CIDR); empty = everyone who can connect
  int threads = 4;               // http.threads: worker threads (1..32), each serves one connection at a time
  double frame_rate_hz = 4;      // http.frame_rate_hz: at most this many JPEG encodes per second (0.1..30)
  int frame_width = 960;         // http.frame_width: JPEG width in px (160..4096), height keeps the aspect
  int jpeg_quality = 80;         // http.jpeg_quality: 10..100
  int timeout_ms = 2000;         // http.timeout_ms: per read / write on a connection (100..60000)
};

HttpConfig parse_http_config(ConfigSection& http);

}  // namespace sphered
