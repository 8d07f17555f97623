#pragma once
// The one interface every capture backend implements (src/capture/<backend>/).
//
// Threading: one capture thread (owned by the runtime) calls start(), next(),
// software_trigger() and stop(). stats() may be called from any thread.
// A backend reconnects by itself (inside next()) after a lost camera, with
// backoff, re-applying every setting; next() reports that through stats().
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "sphered/frame.hpp"

namespace sphered {

struct SourceStats {
  std::uint64_t frames = 0;                     // frames delivered by next() (any status)
  std::uint64_t incomplete = 0;                 // delivered with status incomplete
  std::uint64_t corrupt = 0;                    // delivered with status corrupt
  std::uint64_t reconnects = 0;                 // successful re-opens after a loss
  std::uint64_t timeouts = 0;                   // next() calls that timed out
  std::map<std::string, std::uint64_t> errors;  // per-kind camera errors (e.g. ArvBufferStatus names)
  bool connected = false;
  std::string last_error;  // human-readable, "" if none
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual std::string describe() const = 0;  // e.g. "aravis 127.0.0.1 (Fake_1)"
  // Opens the device and starts acquisition. Throws StartupError when the
  // configuration cannot work at all (bad device name syntax, missing folder);
  // a camera that is merely absent is retried by next() instead.
  virtual void start() = 0;
  // Waits up to `timeout` for the next frame. nullopt on timeout (or while
  // reconnecting). Frames with status != ok are delivered so they are counted.
  virtual std::optional<Frame> next(std::chrono::milliseconds timeout) = 0;
  // Trigger one frame in software-trigger mode; no-op elsewhere.
  virtual void software_trigger() {}
  // Force a close + reopen (used after a stall). Called on the capture thread.
  virtual void reopen() {}
  // Stops acquisition; every buffer is returned. Idempotent.
  virtual void stop() = 0;
  virtual SourceStats stats() const = 0;
};

}  // namespace sphered
