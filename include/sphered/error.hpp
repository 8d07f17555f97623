#pragma once
// Error policy (one rule for the whole code base):
//  * Configuration, start-up and command-line problems throw (ConfigError,
//    StartupError). They are caught once in main(), printed, and the process
//    exits with code 2 (bad arguments / config) or 1 (start-up failure).
//  * The per-frame path never throws on bad data. A corrupt frame, a sphere that
//    fails a plausibility check or a failed fit is a *value*: Measurement and
//    SphereResult carry a status and a human-readable reason, counters count it,
//    and the next frame is processed. Exceptions that escape a per-frame call
//    are bugs; the runtime catches them at the thread boundary, logs and counts.
//  * Capture backends report camera trouble through FrameSource status and
//    counters and reconnect themselves; they throw only from open() at start-up.
#include <cstddef>
#include <stdexcept>
#include <string>

namespace sphered {

// A configuration value broke a rule. what() names key, value and rule; key
// and value are cut to kMaxShown characters (a 50 MB value must not become a
// 50 MB log line).
class ConfigError : public std::runtime_error {
 public:
  static constexpr std::size_t kMaxShown = 160;
  static std::string clip(std::string s) {
    if (s.size() <= kMaxShown) return s;
    const std::size_t n = s.size();
    s.resize(kMaxShown);
    return s + "... (" + std::to_string(n) + " characters)";
  }
  ConfigError(std::string key, std::string value, std::string rule)
      : std::runtime_error("config: key '" + clip(key) + "' = " + clip(value) + ": " + rule),
        key_(clip(std::move(key))),
        value_(clip(std::move(value))),
        rule_(std::move(rule)) {}
  explicit ConfigError(const std::string& message) : std::runtime_error("config: " + message) {}
  const std::string& key() const noexcept { return key_; }
  const std::string& value() const noexcept { return value_; }
  const std::string& rule() const noexcept { return rule_; }

 private:
  std::string key_, value_, rule_;
};

// Something needed to start could not be had (device, port, file).
class StartupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace sphered
