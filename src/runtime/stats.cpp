#include "runtime/stats.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>

namespace sphered {

void LatencyHistogram::record(std::int64_t latency_us) {
  if (latency_us < 0) latency_us = 0;
  const auto bin = std::min<std::size_t>(static_cast<std::size_t>(latency_us / kBinUs), kBins);
  ++bins_[bin];
  ++count_;
  sum_us_ += latency_us;
  max_us_ = std::max(max_us_, latency_us);
}

void LatencyHistogram::reset() {
  std::fill(bins_.begin(), bins_.end(), 0u);
  count_ = 0;
  max_us_ = sum_us_ = 0;
}

double LatencyHistogram::percentile_ms(double q) const {
  if (count_ == 0) return 0;
  q = std::clamp(q, 0.0, 1.0);
  // Smallest bin whose cumulative count reaches ceil(q * n) (at least one sample).
  const auto rank = std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_))));
  std::uint64_t cum = 0;
  for (std::size_t i = 0; i <= kBins; ++i) {
    cum += bins_[i];
    if (cum >= rank) {
      if (i == kBins) return max_ms();  // overflow bin: the maximum is the honest figure
      const double edge_ms = static_cast<double>((static_cast<std::int64_t>(i) + 1) * kBinUs) / 1000.0;
      return std::min(edge_ms, max_ms());
    }
  }
  return max_ms();
}

ProcessUsage process_usage() {
  ProcessUsage u;
  rusage ru{};
  if (getrusage(RUSAGE_SELF, &ru) == 0) {
    u.cpu_s = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
              static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
    u.max_rss_mb = static_cast<double>(ru.ru_maxrss) / 1024.0;  // Linux: kilobytes
  }
  std::ifstream statm("/proc/self/statm");
  long size_pages = 0, resident_pages = 0;
  if (statm >> size_pages >> resident_pages)
    u.rss_mb = static_cast<double>(resident_pages) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
  return u;
}

}  // namespace sphered
