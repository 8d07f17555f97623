#include "runtime/notify.hpp"

#include <cstdlib>

#include <spdlog/spdlog.h>

#if SPHERED_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace sphered {

ServiceNotifier::ServiceNotifier() {
#if SPHERED_HAVE_SYSTEMD
  const char* sock = std::getenv("NOTIFY_SOCKET");
  active_ = sock && *sock;
  std::uint64_t usec = 0;
  // unset_environment = 0: children (none today) and tests may read them too.
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_ = std::chrono::microseconds(usec);
  if (active_)
    spdlog::debug("systemd: notify socket {}, watchdog {}", sock,
                  watchdog_.count() ? std::to_string(watchdog_.count()) + " us" : std::string("off"));
#else
  if (std::getenv("NOTIFY_SOCKET"))
    spdlog::warn("systemd: NOTIFY_SOCKET is set but sphered was built without libsystemd; not notifying");
#endif
}

void ServiceNotifier::send(const std::string& state) {
  if (!active_) return;
#if SPHERED_HAVE_SYSTEMD
  const int r = sd_notify(0, state.c_str());
  if (r < 0) spdlog::warn("systemd: sd_notify failed: {}", r);
#else
  (void)state;
#endif
}

void ServiceNotifier::ready(const std::string& s) { send("READY=1\nSTATUS=" + s); }
void ServiceNotifier::watchdog() { send("WATCHDOG=1"); }
void ServiceNotifier::status(const std::string& s) { send("STATUS=" + s); }
void ServiceNotifier::stopping() { send("STOPPING=1\nSTATUS=stopping"); }
void ServiceNotifier::reloading() { send("RELOADING=1\nSTATUS=reloading the configuration"); }

}  // namespace sphered
