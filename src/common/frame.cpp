#include "sphered/frame.hpp"

#include <ctime>

namespace sphered {

const char* to_string(FrameStatus s) {
  switch (s) {
    case FrameStatus::ok: return "ok";
    case FrameStatus::incomplete: return "incomplete";
    case FrameStatus::corrupt: return "corrupt";
  }
  return "?";
}

static std::int64_t clock_ns(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
std::int64_t now_realtime_ns() { return clock_ns(CLOCK_REALTIME); }
std::int64_t now_monotonic_ns() { return clock_ns(CLOCK_MONOTONIC); }

}  // namespace sphered
