#pragma once
// The live pipeline: capture thread -> FrameSlot -> measurement thread ->
// ResultStore, with the counters the stats line, sd_notify and the Modbus
// status registers read.
//
// Who calls what:
//  * Owner thread (the daemon's main loop): constructor, start(), stop(),
//    destructor, and the read-only accessors (report(), last_processed_ns(), ...),
//    which may also be called from any other thread.
//  * Capture thread (started by start()): the only caller of the FrameSource
//    (start() excepted, which runs on the owner thread so a bad device is a
//    StartupError there): next(), reopen(), stop(). It puts frames into the
//    slot, counts received / incomplete / corrupt frames, detects a stall (no
//    frame for camera.frame_timeout_ms: error frame_timeout, or camera_lost
//    when the source says it is disconnected) and, once stalled for
//    camera.reopen_after_ms, calls FrameSource::reopen() (again every
//    reopen_after_ms while the stall lasts).
//  * Measurement thread: takes frames from the slot, asks
//    MeasurementControl::on_frame() whether to measure, runs the measure
//    function (Pipeline::measure), publishes every processed frame to the
//    ResultStore (a frame that is incomplete/corrupt publishes a result with
//    status error, so the PLC's result counter moves and the error is
//    visible), sets the StatusBoard error code, and appends the JSON line when
//    output.jsonl is set. Exceptions escaping the measure function are caught
//    there, logged, and published as an `internal` error result.
//  * update() (any thread, the daemon's main loop on SIGHUP): hands a new
//    measure function / expected count / JSON Lines writer to the measurement
//    thread, which applies it between two frames; the frame in progress
//    finishes with the old one. The camera is not touched.
#include <atomic>
#include <cstdio>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "io/jsonl_writer.hpp"
#include "sphered/capture/frame_source.hpp"
#include "runtime/frame_slot.hpp"
#include "sphered/log_limit.hpp"
#include "sphered/state/result_store.hpp"
#include "runtime/stats.hpp"
#include "sphered/state/status.hpp"

namespace sphered {

// What the measurement thread runs per frame (the application passes a
// Pipeline's measure). Called on the measurement thread only.
using MeasureFn = std::function<Measurement(const Frame&)>;

// The few settings the runtime needs; the application fills them from its
// configuration (the runtime does not see the whole Config).
struct RuntimeOptions {
  int frame_timeout_ms = 2000;   // camera.frame_timeout_ms: no frame for this long = stalled
  int reopen_after_ms = 5000;    // camera.reopen_after_ms: stalled this long = FrameSource::reopen()
  int expected_spheres = 0;      // sphere.expected_count: fewer valid spheres = error fewer_spheres
  std::string jsonl;             // output.jsonl: "" = off, "-" = stdout, else appended to this file
  JsonlRotation jsonl_rotation;  // output.jsonl_max_mb, output.jsonl_keep
  // Publish each frame with its result (PublishedResult::frame) for readers
  // that show or save it (http.enabled, output.save_frames). A move of the
  // Frame's handle, never a copy of its pixels; the backend buffer returns to
  // its pool when the last snapshot holding it is dropped (at most the latest
  // result's and whatever a reader holds briefly).
  bool publish_frames = false;
};

// What a configuration reload changes in a running Runtime (see update()).
struct RuntimeUpdate {
  MeasureFn measure;           // empty = keep the current one
  int expected_spheres = 0;    // sphere.expected_count
  bool replace_jsonl = false;  // true: jsonl replaces the writer (nullptr = stop writing)
  std::unique_ptr<JsonlWriter> jsonl;
  JsonlRotation jsonl_rotation;  // applied to the kept writer when !replace_jsonl
};

// Figures for one stats line.
struct RuntimeReport {
  double interval_s = 0;                                              // wall time the interval figures cover
  double fps = 0;                                                     // results published per second in the interval
  double cpu_pct = 0;                                                 // process CPU in the interval, 100 = one core
  double latency_ms_p50 = 0, latency_ms_p99 = 0, latency_ms_max = 0;  // interval
  double rss_mb = 0, max_rss_mb = 0;
  std::uint64_t skipped = 0;        // frames not measured (trigger mode / offline)
  std::uint64_t timeouts = 0;       // FrameSource::next() timeouts
  std::uint64_t stall_reopens = 0;  // reopen() calls after a stall
  StatusSnapshot status;
  std::string source_last_error;
  std::map<std::string, std::uint64_t> camera_errors_by_kind;  // FrameSource::stats().errors
};

class Runtime {
 public:
  Runtime(const RuntimeOptions& options, std::unique_ptr<FrameSource> source, ResultStore& results, StatusBoard& status,
          MeasurementControl& control, MeasureFn measure);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  // Starts the source and both threads. Throws StartupError (source start-up,
  // output.jsonl that cannot be opened).
  void start();
  // Stops both threads and the source; returns within about 150 ms plus the
  // time of one measurement. Idempotent.
  void stop();

  bool first_frame_seen() const { return first_frame_.load(); }
  // CLOCK_MONOTONIC of the last frame the measurement thread took from the
  // slot (0 = none yet): "frames are flowing through the pipeline".
  std::int64_t last_processed_ns() const { return last_processed_ns_.load(); }
  std::uint64_t results_published() const { return published_.load(); }

  // Interval figures since the previous report(reset = true); totals in `status`.
  RuntimeReport report(bool reset_interval);
  // Whole-run figures (since start()).
  RuntimeReport report_total();
  const FrameSource& source() const { return *source_; }

  // Queues `u` for the measurement thread, which applies it before the next
  // frame it takes (a later update() before that replaces an earlier one).
  // Any thread.
  void update(RuntimeUpdate u);

 private:
  void capture_loop();
  void measure_loop();
  void publish(Measurement m, double proc_ms, bool measured, bool internal, std::shared_ptr<const Frame> frame);
  void refresh_source_counters();
  void apply_pending_update();

  const RuntimeOptions opts_;
  std::atomic<int> expected_spheres_;
  std::unique_ptr<FrameSource> source_;
  ResultStore& results_;
  StatusBoard& status_;
  MeasurementControl& control_;
  MeasureFn measure_;
  FrameSlot slot_;
  std::atomic<bool> running_{false};
  std::atomic<bool> first_frame_{false};
  std::atomic<std::int64_t> last_processed_ns_{0};
  std::atomic<std::uint64_t> published_{0}, skipped_{0}, stall_reopens_{0};
  std::thread capture_, measure_thread_;
  // output.jsonl (or stdout); used by the measurement thread only once running.
  std::unique_ptr<JsonlWriter> jsonl_;
  std::mutex update_mu_;  // guards pending_
  std::optional<RuntimeUpdate> pending_;
  std::atomic<bool> has_pending_{false};
  // Camera lost / back / reopening and per-frame errors: at most 5 lines of a
  // kind per 10 s, the rest counted in the next line.
  LogLimiter log_limit_;

  mutable std::mutex stats_mu_;  // guards the histograms and interval marks
  LatencyHistogram lat_interval_, lat_total_;
  std::int64_t interval_start_ns_ = 0, run_start_ns_ = 0;
  double interval_cpu_s_ = 0, run_cpu_s_ = 0;
  std::uint64_t interval_published_ = 0;
};

}  // namespace sphered
