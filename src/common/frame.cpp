#include "sphered/frame.hpp"

#include <ctime>

namespace sphered {

const char* to_string(FrameStatus s) { return enum_name(kFrameStatusNames, s); }

static std::int64_t clock_ns(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
std::int64_t now_realtime_ns() { return clock_ns(CLOCK_REALTIME); }
std::int64_t now_monotonic_ns() { return clock_ns(CLOCK_MONOTONIC); }

}  // namespace sphered
