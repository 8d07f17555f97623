#pragma once
// systemd service notification (sd_notify): READY=1, WATCHDOG=1, STATUS=,
// STOPPING=1. Inactive (every call a no-op) when NOTIFY_SOCKET is not set or
// sphered was built without libsystemd (SPHERED_WITH_SYSTEMD=OFF).
//
// Threading: used by the daemon's main loop thread only.
#include <chrono>
#include <string>

namespace sphered {

class ServiceNotifier {
 public:
  ServiceNotifier();  // reads NOTIFY_SOCKET, WATCHDOG_USEC, WATCHDOG_PID
  bool active() const { return active_; }
  // WatchdogSec= as seen through WATCHDOG_USEC; zero when no watchdog applies to us.
  std::chrono::microseconds watchdog_interval() const { return watchdog_; }

  void ready(const std::string& status);
  void watchdog();
  void status(const std::string& status);
  void stopping();
  void reloading();  // RELOADING=1: a configuration reload starts; ready() ends it

 private:
  void send(const std::string& state);
  bool active_ = false;
  std::chrono::microseconds watchdog_{0};
};

}  // namespace sphered
