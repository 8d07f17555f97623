#include "http/http_config.hpp"

#include <arpa/inet.h>

#include <array>
#include <cstdint>

#include "sphered/config_section.hpp"

namespace sphered {

HttpConfig parse_http_config(ConfigSection& s) {
  HttpConfig h;
  h.enabled = s.boolean("enabled", h.enabled);
  h.listen = s.string("listen", h.listen);
  {
    std::array<std::uint8_t, 16> buf{};
    if (inet_pton(AF_INET, h.listen.c_str(), buf.data()) != 1 && inet_pton(AF_INET6, h.listen.c_str(), buf.data()) != 1)
      s.fail("listen", "'" + h.listen + "'", "must be an IPv4 or IPv6 address (e.g. 127.0.0.1, 0.0.0.0, ::)");
  }
  h.port = static_cast<int>(s.integer("port", h.port, 1, 65535));
  h.allow = parse_ip_networks(s, "allow");
  h.threads = static_cast<int>(s.integer("threads", h.threads, 1, 32));
  h.frame_rate_hz = s.number("frame_rate_hz", h.frame_rate_hz, 0.1, 30);
  h.frame_width = static_cast<int>(s.integer("frame_width", h.frame_width, 160, 4096));
  h.jpeg_quality = static_cast<int>(s.integer("jpeg_quality", h.jpeg_quality, 10, 100));
  h.timeout_ms = static_cast<int>(s.integer("timeout_ms", h.timeout_ms, 100, 60000));
  s.finish();
  return h;
}

}  // namespace sphered
