#pragma once
// Rate limit for log lines that can repeat at camera or network rate
// (camera lost / back, Modbus clients connecting, the same error per frame):
// per key at most `burst` lines per `window`; the lines held back are counted
// and the next line of that key that is let through says how many were
// suppressed. Under systemd this keeps the journal readable and keeps
// journald's own rate limit (which drops lines silently) from kicking in.
//
// Thread-safe (one mutex); cheap enough for the per-frame path's error cases.
#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace sphered {

class LogLimiter {
 public:
  using Clock = std::chrono::steady_clock;
  explicit LogLimiter(std::chrono::milliseconds window = std::chrono::seconds(10), int burst = 5)
      : window_(window), burst_(burst) {}

  // nullopt: do not log this one. Otherwise log it; the value is the number of
  // lines of this key suppressed since the last one logged (see suffix()).
  std::optional<std::uint64_t> admit(const std::string& key, Clock::time_point now = Clock::now()) {
    std::lock_guard lk(mu_);
    Entry& e = entries_[key];
    if (e.count == 0 || now - e.window_start >= window_) {
      e.window_start = now;
      e.count = 0;
    }
    if (e.count >= burst_) {
      ++e.suppressed;
      return std::nullopt;
    }
    ++e.count;
    const std::uint64_t s = e.suppressed;
    e.suppressed = 0;
    return s;
  }

  // " (N similar lines suppressed)" or "".
  static std::string suffix(std::uint64_t suppressed) {
    return suppressed ? " (" + std::to_string(suppressed) + " similar lines suppressed)" : std::string();
  }

 private:
  struct Entry {
    Clock::time_point window_start{};
    int count = 0;
    std::uint64_t suppressed = 0;
  };
  std::mutex mu_;
  std::map<std::string, Entry> entries_;
  const std::chrono::milliseconds window_;
  const int burst_;
};

}  // namespace sphered
