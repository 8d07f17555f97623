#pragma once
// Live daemon state shared between the runtime threads and the readers
// (Modbus server, sd_notify, periodic log). Writers: capture and measurement
// threads (counters, camera state), the Modbus thread (control requests).
// Readers: any thread, via snapshot(). All fields are atomics or mutex-held.
#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>

#include "sphered/enum_names.hpp"

namespace sphered {

// Error codes as the PLC sees them (Modbus input register 3). Stable numbers:
// append only.
enum class ErrorCode : std::uint16_t {
  none = 0,
  no_sphere = 1,      // last frame measured had no sphere
  fewer_spheres = 2,  // fewer valid spheres than sphere.expected_count
  camera_lost = 3,    // control lost / device gone, reconnecting
  frame_timeout = 4,  // no frame within camera.frame_timeout_ms
  fit_rejected = 5,   // a sphere was found but failed the plausibility checks
  frame_corrupt = 6,  // last frame incomplete or corrupt
  plc_watchdog = 7,   // PLC heartbeat register stopped changing
  internal = 8,       // unexpected exception on the frame path (a bug; logged)
};
inline constexpr EnumTable<ErrorCode, 9> kErrorCodeNames{{{ErrorCode::none, "none"},
                                                          {ErrorCode::no_sphere, "no_sphere"},
                                                          {ErrorCode::fewer_spheres, "fewer_spheres"},
                                                          {ErrorCode::camera_lost, "camera_lost"},
                                                          {ErrorCode::frame_timeout, "frame_timeout"},
                                                          {ErrorCode::fit_rejected, "fit_rejected"},
                                                          {ErrorCode::frame_corrupt, "frame_corrupt"},
                                                          {ErrorCode::plc_watchdog, "plc_watchdog"},
                                                          {ErrorCode::internal, "internal"}}};
const char* to_string(ErrorCode c);

struct StatusSnapshot {
  bool running = false;
  bool camera_ok = false;
  bool calibration_valid = false;
  ErrorCode error = ErrorCode::none;
  std::string last_error_text;
  std::uint64_t frames_received = 0, frames_measured = 0, frames_dropped = 0;
  std::uint64_t frames_incomplete = 0, frames_corrupt = 0, camera_errors = 0, reconnects = 0;
  double processing_ms_last = 0, processing_ms_mean = 0, processing_ms_max = 0;
  double latency_ms_last = 0, latency_ms_max = 0;
  double fps = 0;
  std::uint64_t output_write_errors = 0;
  bool output_failing = false;
};

class StatusBoard {
 public:
  std::atomic<bool> running{false};
  std::atomic<bool> camera_ok{false};
  std::atomic<bool> calibration_valid{false};
  std::atomic<std::uint64_t> frames_received{0}, frames_measured{0}, frames_dropped{0};
  std::atomic<std::uint64_t> frames_incomplete{0}, frames_corrupt{0}, camera_errors{0}, reconnects{0};
  // output.jsonl: lines that could not be written (full disk, closed pipe),
  // and whether the last write failed (Modbus status bit 13).
  std::atomic<std::uint64_t> output_write_errors{0};
  std::atomic<bool> output_failing{false};

  void set_error(ErrorCode c, std::string text) {
    std::lock_guard lk(mu_);
    error_ = c;
    error_text_ = std::move(text);
  }
  void clear_error() { set_error(ErrorCode::none, {}); }
  void record_processing(double ms, double latency_ms) {
    std::lock_guard lk(mu_);
    ++n_proc_;
    proc_last_ = ms;
    proc_sum_ += ms;
    if (ms > proc_max_) proc_max_ = ms;
    lat_last_ = latency_ms;
    if (latency_ms > lat_max_) lat_max_ = latency_ms;
  }
  void set_fps(double fps) {
    std::lock_guard lk(mu_);
    fps_ = fps;
  }
  StatusSnapshot snapshot() const {
    StatusSnapshot s;
    s.running = running;
    s.camera_ok = camera_ok;
    s.calibration_valid = calibration_valid;
    s.frames_received = frames_received;
    s.frames_measured = frames_measured;
    s.frames_dropped = frames_dropped;
    s.frames_incomplete = frames_incomplete;
    s.frames_corrupt = frames_corrupt;
    s.camera_errors = camera_errors;
    s.reconnects = reconnects;
    s.output_write_errors = output_write_errors;
    s.output_failing = output_failing;
    std::lock_guard lk(mu_);
    s.error = error_;
    s.last_error_text = error_text_;
    s.processing_ms_last = proc_last_;
    s.processing_ms_mean = n_proc_ ? proc_sum_ / static_cast<double>(n_proc_) : 0;
    s.processing_ms_max = proc_max_;
    s.latency_ms_last = lat_last_;
    s.latency_ms_max = lat_max_;
    s.fps = fps_;
    return s;
  }

 private:
  mutable std::mutex mu_;
  ErrorCode error_ = ErrorCode::none;
  std::string error_text_;
  std::uint64_t n_proc_ = 0;
  double proc_last_ = 0, proc_sum_ = 0, proc_max_ = 0, lat_last_ = 0, lat_max_ = 0, fps_ = 0;
};

// What the PLC asks of the measurement thread. The Modbus thread writes; the
// measurement thread calls on_frame() once per complete frame to decide
// whether to measure it. In continuous mode every frame is measured; in
// trigger mode only the first frame that *arrives after* trigger().
class MeasurementControl {
 public:
  struct Decision {
    bool measure = true;
    bool triggered = false;  // this measurement answers a trigger
    std::uint16_t tag = 0;   // trigger tag to echo
  };

  // Modbus thread
  void set_trigger_mode(bool on) {
    std::lock_guard lk(mu_);
    trigger_mode_ = on;
    if (!on) pending_.reset();
  }
  void trigger(std::uint16_t tag) {
    std::lock_guard lk(mu_);
    pending_ = tag;
  }
  void set_offline(bool off) { offline_ = off; }

  // Any thread
  bool trigger_mode() const {
    std::lock_guard lk(mu_);
    return trigger_mode_;
  }
  bool trigger_pending() const {
    std::lock_guard lk(mu_);
    return pending_.has_value();
  }
  bool offline() const { return offline_; }

  // Measurement thread
  Decision on_frame() {
    Decision d;
    if (offline_) {
      d.measure = false;
      return d;
    }
    std::lock_guard lk(mu_);
    if (!trigger_mode_) return d;
    if (!pending_) {
      d.measure = false;
      return d;
    }
    d.triggered = true;
    d.tag = *pending_;
    pending_.reset();
    return d;
  }

 private:
  mutable std::mutex mu_;
  bool trigger_mode_ = false;
  std::optional<std::uint16_t> pending_;
  std::atomic<bool> offline_{false};
};

}  // namespace sphered
