#pragma once
// What the status page counts itself, from the published results: the
// processing-time and latency histograms (Prometheus buckets), the last
// errors, and the text of /metrics.
//
// Threading: on_result() runs on the measurement thread (a ResultStore
// listener): atomics only, plus a short mutex-held append when the error text
// changes. Everything else: any thread.
#include <array>
#include <atomic>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "sphered/state/result_store.hpp"
#include "sphered/state/status.hpp"

namespace sphered {

// Cumulative histogram with fixed upper bounds (seconds), lock-free.
class Histogram {
 public:
  explicit Histogram(std::vector<double> bounds_s);
  void observe(double seconds);
  // Prometheus text for `name` (type line, _bucket{le=..}, _sum, _count).
  std::string render(const std::string& name, const std::string& help) const;

 private:
  std::vector<double> bounds_;
  std::unique_ptr<std::atomic<std::uint64_t>[]> counts_;  // bounds_.size() + 1 (the +Inf bucket)
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::uint64_t> sum_ns_{0};
};

struct ErrorEvent {
  std::int64_t realtime_ns = 0;
  std::uint64_t frame = 0;
  std::string text;
};

class ResultMetrics {
 public:
  ResultMetrics();
  void on_result(const PublishedResult& r);  // measurement thread
  const Histogram& processing() const { return processing_; }
  const Histogram& latency() const { return latency_; }
  std::vector<ErrorEvent> last_errors() const;  // newest first, at most kMaxErrors
  static constexpr std::size_t kMaxErrors = 10;

 private:
  Histogram processing_, latency_;
  mutable std::mutex mu_;
  std::deque<ErrorEvent> errors_;
  std::string last_text_;
};

// Everything /metrics shows that does not come from ResultMetrics.
struct MetricsInput {
  StatusSnapshot status;
  std::map<std::string, std::uint64_t> camera_errors_by_kind;
  bool modbus_enabled = false;
  std::uint32_t modbus_clients = 0;
  std::uint64_t modbus_connections_refused = 0;
  // By the request's function code byte; exceptions by (function, exception code). Only codes seen.
  std::map<int, std::uint64_t> modbus_requests_by_fc;
  std::map<std::pair<int, int>, std::uint64_t> modbus_exceptions_by_fc;
  std::shared_ptr<const PublishedResult> latest;
  std::uint64_t http_requests = 0, http_refused = 0, frames_encoded = 0;
};

// A Modbus function or exception code as the specification writes it and the
// labels of /metrics carry it: "0x04", "0x2B".
std::string modbus_code(int code);

std::string render_metrics(const MetricsInput& in, const ResultMetrics& rm);

}  // namespace sphered
