#pragma once
// Helpers shared by the Modbus tests: synthetic results whose every field is
// a function of one number (so a reader can tell whether a block mixes two
// results), and a raw TCP client for hostile frames.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "sphered/measurement.hpp"
#include "modbus/register_image.hpp"
#include "modbus/register_map.hpp"

namespace sphered::modbus::testing {

// A measurement derived from `k`: k % 9 spheres (sphere 2 invalid when there
// are more than 3), positions and timestamps computed from k.
inline Measurement synthetic_measurement(std::uint64_t k) {
  Measurement m;
  m.frame.source_frame_id = k * 7 + 3;
  m.frame.sequence = k;
  m.frame.t_realtime_ns = 1'700'000'000'000'000'000LL + static_cast<std::int64_t>(k) * 40'000'000LL;
  m.trigger_tag = static_cast<std::uint16_t>(k * 3);
  const int n = static_cast<int>(k % 9);
  m.status = n > 0 ? MeasureStatus::ok : MeasureStatus::no_sphere;
  for (int i = 0; i < n; ++i) {
    SphereResult s;
    s.id = i;
    s.valid = !(n > 3 && i == 2);
    s.position_mm =
        cv::Vec3d(static_cast<double>(k % 1000) * 0.5 + i, -10.0 * i - static_cast<double>(k % 13), 500.0 + i);
    s.fit_rms_px = 0.01 * (i + 1);
    s.edge_points = 100;
    m.spheres.push_back(s);
  }
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (m.spheres[static_cast<std::size_t>(i)].valid && m.spheres[static_cast<std::size_t>(j)].valid)
        m.distances.push_back({i, j,
                               cv::norm(m.spheres[static_cast<std::size_t>(i)].position_mm -
                                        m.spheres[static_cast<std::size_t>(j)].position_mm)});
  return m;
}

// Checks that a full block (registers 0..121) is one synthetic result; the
// result's own counter k is recovered from the frame id. Returns an empty
// string if consistent, else what is wrong. `triggered`: the trigger tag is
// the PLC's, not the synthetic one.
inline std::string check_block(const std::uint16_t* b, FloatWordOrder order, bool triggered = false) {
  if (b[ir::magic] != kMagic || b[ir::map_version] != kMapVersion) return "bad magic/version";
  const std::uint32_t s0 = get_u32(b + ir::seq_begin), s1 = get_u32(b + ir::seq_end);
  if (s0 != s1) return "seq begin " + std::to_string(s0) + " != seq end " + std::to_string(s1);
  if (s0 == 0) return {};
  const std::uint32_t fid = get_u32(b + ir::frame_counter);
  if (fid < 3 || (fid - 3) % 7 != 0) return "frame id " + std::to_string(fid) + " not of a synthetic result";
  const std::uint64_t k = (fid - 3) / 7;
  const Measurement m = synthetic_measurement(k);
  if (get_u64(b + ir::timestamp_us) != static_cast<std::uint64_t>(m.frame.t_realtime_ns / 1000))
    return "timestamp mixed";
  if (b[ir::n_spheres] != m.spheres.size()) return "sphere count mixed";
  if (!triggered && b[ir::trigger_tag] != m.trigger_tag) return "trigger tag mixed";
  for (int i = 0; i < kMaxSpheres; ++i) {
    const std::uint16_t* p = b + ir::spheres + ir::kSphereStride * i;
    const bool have = i < static_cast<int>(m.spheres.size()) && m.spheres[static_cast<std::size_t>(i)].valid;
    if (((b[ir::valid_bits] >> i) & 1) != (have ? 1 : 0)) return "valid bits mixed";
    for (int c = 0; c < 3; ++c) {
      const float v = get_f32(p + 2 * c, order);
      if (have ? v != static_cast<float>(m.spheres[static_cast<std::size_t>(i)].position_mm[c]) : !std::isnan(v))
        return "sphere " + std::to_string(i) + " coordinate mixed";
    }
  }
  return {};
}

// A blocking raw TCP client with receive timeouts, for frames no library sends.
class RawClient {
 public:
  explicit RawClient(std::uint16_t port, const char* bind_addr = nullptr) {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (bind_addr) {
      sockaddr_in b{};
      b.sin_family = AF_INET;
      inet_pton(AF_INET, bind_addr, &b.sin_addr);
      ::bind(fd_, reinterpret_cast<sockaddr*>(&b), sizeof b);
    }
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    int one = 1;
    ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  }
  ~RawClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;

  bool connected() const { return connected_; }
  bool send(const std::vector<std::uint8_t>& bytes) {
    return ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size());
  }
  // Reads one MBAP frame. nullopt on timeout; empty vector if the server closed.
  std::optional<std::vector<std::uint8_t>> recv_frame(
      std::chrono::milliseconds timeout = std::chrono::milliseconds(2000)) {
    std::vector<std::uint8_t> buf;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::size_t want = 6;
    while (buf.size() < want) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return std::nullopt;
      std::uint8_t tmp[512];
      const ssize_t n = ::recv(fd_, tmp, std::min<std::size_t>(sizeof tmp, want - buf.size()), 0);
      if (n <= 0) return std::vector<std::uint8_t>{};
      buf.insert(buf.end(), tmp, tmp + n);
      if (buf.size() >= 6) want = 6u + ((buf[4] << 8) | buf[5]);
    }
    return buf;
  }
  // True if the server closed the connection within `timeout`.
  bool closed_by_peer(std::chrono::milliseconds timeout = std::chrono::milliseconds(2000)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return false;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
      std::uint8_t tmp[512];
      const ssize_t n = ::recv(fd_, tmp, sizeof tmp, 0);
      if (n <= 0) return true;  // EOF or reset; bytes before it are ignored
    }
  }

 private:
  int fd_ = -1;
  bool connected_ = false;
};

// MBAP frame builder: header with `length` = unit + pdu unless overridden.
inline std::vector<std::uint8_t> mbap(std::uint16_t tid, const std::vector<std::uint8_t>& pdu, std::uint8_t unit = 1,
                                      std::optional<std::uint16_t> length = std::nullopt, std::uint16_t protocol = 0) {
  const std::uint16_t len = length ? *length : static_cast<std::uint16_t>(pdu.size() + 1);
  std::vector<std::uint8_t> f{static_cast<std::uint8_t>(tid >> 8),
                              static_cast<std::uint8_t>(tid),
                              static_cast<std::uint8_t>(protocol >> 8),
                              static_cast<std::uint8_t>(protocol),
                              static_cast<std::uint8_t>(len >> 8),
                              static_cast<std::uint8_t>(len),
                              unit};
  f.insert(f.end(), pdu.begin(), pdu.end());
  return f;
}

inline std::vector<std::uint8_t> read_pdu(std::uint8_t function, std::uint16_t addr, std::uint16_t qty) {
  return {function, static_cast<std::uint8_t>(addr >> 8), static_cast<std::uint8_t>(addr),
          static_cast<std::uint8_t>(qty >> 8), static_cast<std::uint8_t>(qty)};
}

}  // namespace sphered::modbus::testing
