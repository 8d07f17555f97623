#include "runtime/runtime.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <spdlog/spdlog.h>

#include "io/jsonl.hpp"
#include "sphered/error.hpp"

namespace sphered {

namespace {

// How long one blocking call may last: bounds the time stop() waits.
constexpr std::chrono::milliseconds kPoll{100};

ErrorCode classify(const Measurement& m, int expected) {
  switch (m.status) {
    case MeasureStatus::no_sphere: return ErrorCode::no_sphere;
    case MeasureStatus::error: return ErrorCode::frame_corrupt;
    case MeasureStatus::ok: break;
  }
  int valid = 0;
  for (const auto& s : m.spheres) valid += s.valid ? 1 : 0;
  if (expected > 0 && valid < expected) return ErrorCode::fewer_spheres;
  if (valid < static_cast<int>(m.spheres.size())) return ErrorCode::fit_rejected;
  return ErrorCode::none;
}

std::string describe_error(const Measurement& m, ErrorCode c, int expected) {
  switch (c) {
    case ErrorCode::none: return {};
    case ErrorCode::no_sphere: return "no sphere in frame " + std::to_string(m.frame.sequence);
    case ErrorCode::frame_corrupt:
    case ErrorCode::internal: return m.error;
    default: break;
  }
  int valid = 0;
  std::string reasons;
  for (const auto& s : m.spheres) {
    if (s.valid)
      ++valid;
    else
      reasons += (reasons.empty() ? "" : "; ") + ("sphere " + std::to_string(s.id) + ": " + s.reason);
  }
  if (c == ErrorCode::fewer_spheres)
    return std::to_string(valid) + " of " + std::to_string(expected) + " expected spheres valid" +
           (reasons.empty() ? "" : " (" + reasons + ")");
  return reasons;
}

}  // namespace

Runtime::Runtime(const RuntimeOptions& options, std::unique_ptr<FrameSource> source, ResultStore& results,
                 StatusBoard& status, MeasurementControl& control, MeasureFn measure)
    : opts_(options),
      expected_spheres_(options.expected_spheres),
      source_(std::move(source)),
      results_(results),
      status_(status),
      control_(control),
      measure_(std::move(measure)) {
  if (!measure_) throw StartupError("runtime: no measurement function");
}

Runtime::~Runtime() { stop(); }

void Runtime::start() {
  if (running_) return;
  if (!opts_.jsonl.empty()) jsonl_ = std::make_unique<JsonlWriter>(opts_.jsonl, opts_.jsonl_rotation);
  spdlog::info("camera: starting {}", source_->describe());
  try {
    source_->start();  // StartupError propagates: nothing else is running yet
  } catch (...) {
    jsonl_.reset();
    throw;
  }
  status_.calibration_valid = true;  // load_config validated it
  status_.running = true;
  {
    std::lock_guard lk(stats_mu_);
    run_start_ns_ = interval_start_ns_ = now_monotonic_ns();
    run_cpu_s_ = interval_cpu_s_ = process_usage().cpu_s;
  }
  running_ = true;
  measure_thread_ = std::thread([this] { measure_loop(); });
  capture_ = std::thread([this] { capture_loop(); });
}

void Runtime::stop() {
  if (!running_.exchange(false)) return;
  if (capture_.joinable()) capture_.join();
  slot_.close();
  if (measure_thread_.joinable()) measure_thread_.join();
  // The capture thread is gone, so the source may be used from here.
  source_->stop();
  refresh_source_counters();
  status_.running = false;
  status_.camera_ok = false;
  jsonl_.reset();
}

void Runtime::refresh_source_counters() {
  const SourceStats s = source_->stats();
  std::uint64_t errors = 0;
  for (const auto& [kind, n] : s.errors) errors += n;
  status_.camera_errors = errors;
  status_.reconnects = s.reconnects + stall_reopens_.load();
}

void Runtime::capture_loop() {
  const std::int64_t timeout_ns = std::int64_t{opts_.frame_timeout_ms} * 1'000'000;
  const std::int64_t reopen_ns = std::int64_t{opts_.reopen_after_ms} * 1'000'000;
  const auto poll = std::min(kPoll, std::chrono::milliseconds(opts_.frame_timeout_ms));
  std::int64_t last_frame = now_monotonic_ns(), last_reopen = 0;
  bool stalled = false;
  while (running_) {
    std::optional<Frame> f;
    try {
      f = source_->next(poll);
    } catch (const std::exception& e) {
      // A backend must not throw here; if one does, say so loudly and keep going.
      if (auto n = log_limit_.admit("capture-threw"))
        spdlog::error("camera: {} threw from next(): {}{}", source_->describe(), e.what(), LogLimiter::suffix(*n));
      status_.set_error(ErrorCode::internal, std::string("capture: ") + e.what());
      std::this_thread::sleep_for(poll);
      continue;
    }
    const std::int64_t now = now_monotonic_ns();
    if (f) {
      status_.frames_received.fetch_add(1);
      if (f->meta.status == FrameStatus::incomplete) status_.frames_incomplete.fetch_add(1);
      if (f->meta.status == FrameStatus::corrupt) status_.frames_corrupt.fetch_add(1);
      if (stalled) {
        if (auto n = log_limit_.admit("camera-back"))
          spdlog::info("camera: frames flowing again after {:.1f} s{}", static_cast<double>(now - last_frame) / 1e9,
                       LogLimiter::suffix(*n));
        stalled = false;
      }
      status_.camera_ok = true;
      last_frame = now;
      slot_.put(std::move(*f));
      status_.frames_dropped = slot_.dropped();
      first_frame_ = true;
      continue;
    }
    if (now - last_frame < timeout_ns) continue;
    if (!stalled) {
      stalled = true;
      status_.camera_ok = false;
      const SourceStats s = source_->stats();
      const bool lost = !s.connected;
      const std::string text = (lost ? std::string("camera lost")
                                     : "no frame for " + std::to_string((now - last_frame) / 1'000'000) + " ms") +
                               (s.last_error.empty() ? "" : " (" + s.last_error + ")");
      status_.set_error(lost ? ErrorCode::camera_lost : ErrorCode::frame_timeout, text);
      if (auto n = log_limit_.admit("camera-stalled")) spdlog::warn("camera: {}{}", text, LogLimiter::suffix(*n));
    }
    if (now - std::max(last_frame, last_reopen) >= reopen_ns) {
      if (auto n = log_limit_.admit("camera-reopen"))
        spdlog::warn("camera: stalled for {:.1f} s, reopening {}{}", static_cast<double>(now - last_frame) / 1e9,
                     source_->describe(), LogLimiter::suffix(*n));
      source_->reopen();
      stall_reopens_.fetch_add(1);
      last_reopen = now_monotonic_ns();
    }
  }
}

void Runtime::publish(Measurement m, double proc_ms, bool measured, bool internal, std::shared_ptr<const Frame> frame) {
  const int expected = expected_spheres_.load();
  const ErrorCode code = internal ? ErrorCode::internal : classify(m, expected);
  const std::string text = describe_error(m, code, expected);
  auto r = results_.publish(std::move(m), std::move(frame));
  published_.fetch_add(1);
  if (measured) status_.frames_measured.fetch_add(1);
  status_.record_processing(proc_ms, static_cast<double>(r->latency_us) / 1000.0);
  if (code == ErrorCode::none)
    status_.clear_error();
  else
    status_.set_error(code, text);
  {
    std::lock_guard lk(stats_mu_);
    lat_interval_.record(r->latency_us);
    lat_total_.record(r->latency_us);
  }
  if (jsonl_) {
    // JsonlWriter flushes each line: a reader tailing the file sees each
    // result, and a full disk or a closed pipe (SIGPIPE is ignored: EPIPE)
    // shows up on this line.
    errno = 0;
    const bool ok = jsonl_->write(to_json_line(r->measurement, jsonl_->next_seq()));
    if (!ok) {
      const int e = errno;
      status_.output_write_errors.fetch_add(1);
      if (!status_.output_failing.exchange(true))
        spdlog::error(
            "output.jsonl '{}': write failed ({}) at result {}: lines are lost until writes succeed again "
            "(counted: output_write_errors in the stats, Modbus status bit 13; logged once)",
            jsonl_->path(), e ? std::strerror(e) : "short write", r->result_seq);
    } else if (status_.output_failing.exchange(false)) {
      spdlog::warn("output.jsonl '{}': writing again ({} lines lost so far)", jsonl_->path(),
                   status_.output_write_errors.load());
    }
  }
}

void Runtime::update(RuntimeUpdate u) {
  std::lock_guard lk(update_mu_);
  pending_ = std::move(u);
  has_pending_ = true;
}

void Runtime::apply_pending_update() {
  std::optional<RuntimeUpdate> u;
  {
    std::lock_guard lk(update_mu_);
    u.swap(pending_);
    has_pending_ = false;
  }
  if (!u) return;
  if (u->measure) measure_ = std::move(u->measure);  // the old pipeline dies here, on its own thread
  expected_spheres_ = u->expected_spheres;
  if (u->replace_jsonl)
    jsonl_ = std::move(u->jsonl);
  else if (jsonl_)
    jsonl_->set_rotation(u->jsonl_rotation);
}

void Runtime::measure_loop() {
  for (;;) {
    if (has_pending_.load()) apply_pending_update();
    std::optional<Frame> f = slot_.take(kPoll);
    if (!f) {
      if (!running_) break;
      continue;
    }
    last_processed_ns_ = now_monotonic_ns();
    if (f->meta.status != FrameStatus::ok) {
      Measurement m;
      m.frame = f->meta;
      m.status = MeasureStatus::error;
      m.error = std::string("frame ") + to_string(f->meta.status) + (f->meta.error.empty() ? "" : ": " + f->meta.error);
      std::shared_ptr<const Frame> keep = opts_.publish_frames ? std::make_shared<const Frame>(std::move(*f)) : nullptr;
      f.reset();
      publish(std::move(m), 0, false, false, std::move(keep));
      continue;
    }
    const MeasurementControl::Decision d = control_.on_frame();
    if (!d.measure) {
      skipped_.fetch_add(1);
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    Measurement m;
    bool internal = false;
    try {
      m = measure_(*f);
    } catch (const std::exception& e) {
      internal = true;
      if (auto n = log_limit_.admit("measure-threw"))
        spdlog::error("measure: frame {} threw (a bug): {}{}", f->meta.sequence, e.what(), LogLimiter::suffix(*n));
      m = Measurement{};
      m.frame = f->meta;
      m.status = MeasureStatus::error;
      m.error = std::string("internal error: ") + e.what();
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    // The PLC set offline while this frame was being measured: the result
    // would be published after the offline bit, a new result in a state that
    // promises none (hostile.modbus_offline_latched caught it on slow builds).
    if (control_.offline() && !d.triggered) {
      skipped_.fetch_add(1);
      continue;
    }
    // Either hand the buffer back before publishing, or (publish_frames) move
    // the Frame - its Mat header and keepalive, not its pixels - into the
    // snapshot; the backend gets the buffer back when the last reader drops it.
    std::shared_ptr<const Frame> keep = opts_.publish_frames ? std::make_shared<const Frame>(std::move(*f)) : nullptr;
    f.reset();
    if (d.triggered) m.trigger_tag = d.tag;
    publish(std::move(m), ms, true, internal, std::move(keep));
  }
}

RuntimeReport Runtime::report(bool reset_interval) {
  refresh_source_counters();
  RuntimeReport r;
  const ProcessUsage u = process_usage();
  const std::int64_t now = now_monotonic_ns();
  const std::uint64_t published = published_.load();
  {
    std::lock_guard lk(stats_mu_);
    r.interval_s = static_cast<double>(now - interval_start_ns_) / 1e9;
    if (r.interval_s > 0) {
      r.fps = static_cast<double>(published - interval_published_) / r.interval_s;
      r.cpu_pct = 100.0 * (u.cpu_s - interval_cpu_s_) / r.interval_s;
    }
    r.latency_ms_p50 = lat_interval_.percentile_ms(0.50);
    r.latency_ms_p99 = lat_interval_.percentile_ms(0.99);
    r.latency_ms_max = lat_interval_.max_ms();
    if (reset_interval) {
      lat_interval_.reset();
      interval_start_ns_ = now;
      interval_cpu_s_ = u.cpu_s;
      interval_published_ = published;
    }
  }
  r.rss_mb = u.rss_mb;
  r.max_rss_mb = u.max_rss_mb;
  r.skipped = skipped_.load();
  r.stall_reopens = stall_reopens_.load();
  const SourceStats s = source_->stats();
  r.timeouts = s.timeouts;
  r.source_last_error = s.last_error;
  r.camera_errors_by_kind = s.errors;
  r.status = status_.snapshot();
  return r;
}

RuntimeReport Runtime::report_total() {
  RuntimeReport r = report(false);
  const ProcessUsage u = process_usage();
  std::lock_guard lk(stats_mu_);
  r.interval_s = static_cast<double>(now_monotonic_ns() - run_start_ns_) / 1e9;
  if (r.interval_s > 0) {
    r.fps = static_cast<double>(published_.load()) / r.interval_s;
    r.cpu_pct = 100.0 * (u.cpu_s - run_cpu_s_) / r.interval_s;
  }
  r.latency_ms_p50 = lat_total_.percentile_ms(0.50);
  r.latency_ms_p99 = lat_total_.percentile_ms(0.99);
  r.latency_ms_max = lat_total_.max_ms();
  return r;
}

}  // namespace sphered
