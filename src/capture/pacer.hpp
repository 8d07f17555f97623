#pragma once
// Frame pacing for the sources that make their own frames (sim, folder):
// absolute CLOCK_MONOTONIC deadlines, so the rate does not drift with the
// time spent producing each frame. Used by one thread (the capture thread).
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdint>

#include "sphered/frame.hpp"

namespace sphered::capture {

class FramePacer {
 public:
  explicit FramePacer(double fps) : period_ns_(static_cast<std::int64_t>(1e9 / fps)) {}

  // The next frame is due now.
  void reset() { next_due_ns_ = now_monotonic_ns(); }

  // Sleeps until the next frame is due, or for at most `timeout`. True when due.
  bool wait_due(std::chrono::milliseconds timeout) const {
    const std::int64_t now = now_monotonic_ns();
    const std::int64_t limit = now + std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
    const std::int64_t until = std::min(next_due_ns_, limit);
    if (until > now) {
      timespec ts{static_cast<time_t>(until / 1'000'000'000), static_cast<long>(until % 1'000'000'000)};
      // EINTR just ends the sleep early; the caller asks again.
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    }
    return now_monotonic_ns() >= next_due_ns_;
  }

  // After a frame was produced. Returns true when production ran more than a
  // whole period late (an overrun): the schedule is then restarted from now
  // instead of bursting to catch up.
  bool advance() {
    next_due_ns_ += period_ns_;
    const std::int64_t now = now_monotonic_ns();
    if (next_due_ns_ + period_ns_ <= now) {
      next_due_ns_ = now;
      return true;
    }
    return false;
  }

  std::int64_t period_ns() const { return period_ns_; }

 private:
  std::int64_t period_ns_;
  std::int64_t next_due_ns_ = 0;
};

}  // namespace sphered::capture
