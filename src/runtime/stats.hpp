#pragma once
// Figures for the periodic stats line and the final line at exit: latency
// percentiles and the process's own CPU and memory use.
//
// Threading: LatencyHistogram is not synchronised; the runtime guards it with
// its own mutex (recorded by the measurement thread, read by the main loop).
#include <array>
#include <cstdint>
#include <vector>

namespace sphered {

// Fixed-resolution histogram: 10 us bins up to 200 ms, one overflow bin.
// Percentiles are reported as the upper edge of the bin that holds them
// (so they never under-state), the maximum exactly.
class LatencyHistogram {
 public:
  static constexpr std::int64_t kBinUs = 10;
  static constexpr std::size_t kBins = 20000;

  void record(std::int64_t latency_us);
  void reset();
  std::uint64_t count() const { return count_; }
  // q in [0, 1]; 0 when empty. Milliseconds.
  double percentile_ms(double q) const;
  double max_ms() const { return static_cast<double>(max_us_) / 1000.0; }
  double mean_ms() const { return count_ ? static_cast<double>(sum_us_) / static_cast<double>(count_) / 1000.0 : 0; }

 private:
  std::vector<std::uint32_t> bins_ = std::vector<std::uint32_t>(kBins + 1, 0);
  std::uint64_t count_ = 0;
  std::int64_t max_us_ = 0, sum_us_ = 0;
};

struct ProcessUsage {
  double cpu_s = 0;       // user + system time since process start
  double rss_mb = 0;      // resident set size now
  double max_rss_mb = 0;  // peak resident set size
};
// Reads getrusage() and /proc/self/statm. Any thread.
ProcessUsage process_usage();

}  // namespace sphered
