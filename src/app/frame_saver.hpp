#pragma once
// output.save_frames: a ring of the last N raw frames in memory, written as a
// folder that `sphered --replay` reads (lossless PNG per frame, in capture
// order, plus results.jsonl: the live JSON line of each frame) on request and
// automatically when a frame's status is an error or a sphere goes invalid.
// Automatic saves are rate-limited (min_interval_s); the folder keeps at most
// max_sets sets, the oldest deleted first.
//
// Threading: the constructor registers a ResultStore listener, which runs on
// the measurement thread and only appends the snapshot's shared_ptr to a
// two-entry inbox (dropping the oldest when the saver is behind: counted).
// The saver's own thread (nice +10) copies the pixels into the ring - so a
// backend buffer is back in its pool within one copy - and writes the sets.
// request_save() may be called from any thread (the daemon's SIGUSR1). start()
// and stop() on the owner thread; the ResultStore must outlive the saver's
// stop() (the listener holds only a shared state that outlives both).
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include "app/config.hpp"
#include "sphered/state/result_store.hpp"

namespace sphered {

struct FrameSaverStats {
  std::uint64_t sets_written = 0, frames_written = 0, write_errors = 0;
  std::uint64_t inbox_dropped = 0;    // results the saver thread was too slow to take
  std::uint64_t auto_suppressed = 0;  // automatic saves skipped by min_interval_s
  std::string last_set;               // folder of the last set written
};

class FrameSaver {
 public:
  // Throws StartupError if save_frames.dir cannot be created.
  FrameSaver(const SaveFramesConfig& config, ResultStore& results);
  ~FrameSaver();
  FrameSaver(const FrameSaver&) = delete;
  FrameSaver& operator=(const FrameSaver&) = delete;

  void start();
  void stop();  // writes nothing more; joins the thread. Idempotent.
  void request_save(std::string why = "request");
  FrameSaverStats stats() const;

  struct Shared;

 private:
  void loop();
  SaveFramesConfig cfg_;
  std::shared_ptr<Shared> shared_;
  std::thread thread_;
};

}  // namespace sphered
