#include "http/metrics.hpp"

#include <cmath>
#include <cstdio>

namespace sphered {

namespace {

std::string num(double v) {
  if (std::isnan(v)) return "NaN";
  char b[48];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

// Label values: backslash, quote and newline escaped (text format 0.0.4).
std::string label(const std::string& v) {
  std::string o;
  for (char c : v) {
    if (c == '\\' || c == '"')
      o += '\\', o += c;
    else if (c == '\n')
      o += "\\n";
    else
      o += c;
  }
  return o;
}

void counter(std::string& o, const std::string& name, const std::string& help, std::uint64_t v) {
  o += "# HELP " + name + " " + help + "\n# TYPE " + name + " counter\n" + name + " " + std::to_string(v) + "\n";
}
void gauge(std::string& o, const std::string& name, const std::string& help, double v) {
  o += "# HELP " + name + " " + help + "\n# TYPE " + name + " gauge\n" + name + " " + num(v) + "\n";
}

}  // namespace

std::string modbus_code(int v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%02X", static_cast<unsigned>(v) & 0xFFu);
  return b;
}

Histogram::Histogram(std::vector<double> bounds_s)
    : bounds_(std::move(bounds_s)), counts_(new std::atomic<std::uint64_t>[bounds_.size() + 1]) {
  for (std::size_t i = 0; i <= bounds_.size(); ++i) counts_[i] = 0;
}

void Histogram::observe(double s) {
  std::size_t i = 0;
  while (i < bounds_.size() && s > bounds_[i]) ++i;
  counts_[i].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  sum_ns_.fetch_add(static_cast<std::uint64_t>(std::max(0.0, s) * 1e9), std::memory_order_relaxed);
}

std::string Histogram::render(const std::string& name, const std::string& help) const {
  std::string o = "# HELP " + name + " " + help + "\n# TYPE " + name + " histogram\n";
  std::uint64_t cum = 0;
  for (std::size_t i = 0; i < bounds_.size(); ++i) {
    cum += counts_[i].load(std::memory_order_relaxed);
    o += name + "_bucket{le=\"" + num(bounds_[i]) + "\"} " + std::to_string(cum) + "\n";
  }
  cum += counts_[bounds_.size()].load(std::memory_order_relaxed);
  // +Inf equals _count by definition; taking it from the buckets keeps them monotonic under concurrent updates.
  o += name + "_bucket{le=\"+Inf\"} " + std::to_string(cum) + "\n";
  o += name + "_sum " + num(static_cast<double>(sum_ns_.load(std::memory_order_relaxed)) / 1e9) + "\n";
  o += name + "_count " + std::to_string(cum) + "\n";
  return o;
}

ResultMetrics::ResultMetrics()
    : processing_({0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2}),
      latency_({0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2}) {}

void ResultMetrics::on_result(const PublishedResult& r) {
  const Measurement& m = r.measurement;
  if (m.status != MeasureStatus::error || m.total_ms > 0) processing_.observe(m.total_ms / 1000.0);
  latency_.observe(static_cast<double>(r.latency_us) / 1e6);
  // Only a change of the error text is an event: a sphere that stays invalid
  // for an hour is one line, not 18000.
  std::string text;
  if (m.status == MeasureStatus::error)
    text = m.error;
  else
    for (const auto& s : m.spheres)
      if (!s.valid) text += (text.empty() ? "" : "; ") + ("sphere " + std::to_string(s.id) + ": " + s.reason);
  std::lock_guard lk(mu_);
  if (text == last_text_) return;
  last_text_ = text;
  if (text.empty()) return;
  errors_.push_front({m.frame.t_realtime_ns ? m.frame.t_realtime_ns : r.published_realtime_ns, m.frame.sequence, text});
  if (errors_.size() > kMaxErrors) errors_.pop_back();
}

std::vector<ErrorEvent> ResultMetrics::last_errors() const {
  std::lock_guard lk(mu_);
  return {errors_.begin(), errors_.end()};
}

std::string render_metrics(const MetricsInput& in, const ResultMetrics& rm) {
  const StatusSnapshot& s = in.status;
  std::string o;
  o.reserve(8192);
  counter(o, "sphered_frames_received_total", "Frames delivered by the camera backend.", s.frames_received);
  counter(o, "sphered_frames_measured_total", "Frames the pipeline measured.", s.frames_measured);
  counter(o, "sphered_frames_dropped_total", "Frames overwritten before the measurement took them.", s.frames_dropped);
  counter(o, "sphered_frames_incomplete_total", "Frames with missing packets (not measured).", s.frames_incomplete);
  counter(o, "sphered_frames_corrupt_total", "Unreadable or wrong-size frames (not measured).", s.frames_corrupt);
  counter(o, "sphered_camera_reconnects_total", "Camera reconnections.", s.reconnects);
  o += "# HELP sphered_camera_errors_total Camera errors by kind (as the backend names them).\n"
       "# TYPE sphered_camera_errors_total counter\n";
  if (in.camera_errors_by_kind.empty())
    o += "sphered_camera_errors_total{kind=\"any\"} " + std::to_string(s.camera_errors) + "\n";
  for (const auto& [k, n] : in.camera_errors_by_kind)
    o += "sphered_camera_errors_total{kind=\"" + label(k) + "\"} " + std::to_string(n) + "\n";
  gauge(o, "sphered_camera_ok", "1 while frames arrive from the camera.", s.camera_ok ? 1 : 0);
  gauge(o, "sphered_fps", "Results published per second (last second).", s.fps);
  gauge(o, "sphered_error_code", "The PLC's error code (Modbus input register 3; 0 = none).",
        static_cast<double>(static_cast<int>(s.error)));
  o += rm.processing().render("sphered_processing_seconds", "Pipeline::measure time per frame.");
  o += rm.latency().render("sphered_latency_seconds", "Frame arrival to result published.");

  o += "# HELP sphered_sphere_valid 1 if the sphere of this id was valid in the latest result.\n"
       "# TYPE sphered_sphere_valid gauge\n";
  if (in.latest)
    for (const auto& sp : in.latest->measurement.spheres)
      o += "sphered_sphere_valid{id=\"" + std::to_string(sp.id) + "\"} " + (sp.valid ? "1" : "0") + "\n";
  gauge(o, "sphered_result_seq", "Sequence number of the latest published result.",
        in.latest ? static_cast<double>(in.latest->result_seq) : 0);

  gauge(o, "sphered_modbus_enabled", "1 if the Modbus server runs.", in.modbus_enabled ? 1 : 0);
  gauge(o, "sphered_modbus_clients", "Modbus clients connected now.", in.modbus_clients);
  counter(o, "sphered_modbus_connections_refused_total", "Modbus connections refused (allow-list, max_clients).",
          in.modbus_connections_refused);
  // Labelled by function code only: a family with no sample (no request yet,
  // or Modbus disabled) is valid text format, and no unlabelled series has to
  // vanish when the first labelled one appears. The totals are the sums.
  o += "# HELP sphered_modbus_requests_total Modbus requests answered, by the request's function code.\n"
       "# TYPE sphered_modbus_requests_total counter\n";
  for (const auto& [fc, n] : in.modbus_requests_by_fc)
    o += "sphered_modbus_requests_total{function=\"" + modbus_code(fc) + "\"} " + std::to_string(n) + "\n";
  o += "# HELP sphered_modbus_exceptions_total Modbus exception responses, by the request's function code and the "
       "exception code.\n"
       "# TYPE sphered_modbus_exceptions_total counter\n";
  for (const auto& [key, n] : in.modbus_exceptions_by_fc)
    o += "sphered_modbus_exceptions_total{function=\"" + modbus_code(key.first) + "\",exception=\"" +
         modbus_code(key.second) + "\"} " + std::to_string(n) + "\n";
  counter(o, "sphered_http_requests_total", "HTTP requests answered by the status page.", in.http_requests);
  counter(o, "sphered_http_refused_total", "HTTP requests refused by http.allow.", in.http_refused);
  counter(o, "sphered_http_frames_encoded_total", "JPEG encodes of the status page (at most http.frame_rate_hz).",
          in.frames_encoded);
  return o;
}

}  // namespace sphered
