#include <gtest/gtest.h>

#include <thread>

#include "runtime/stats.hpp"

using namespace sphered;

TEST(LatencyHistogram, PercentilesAreBinUpperEdges) {
  LatencyHistogram h;
  EXPECT_EQ(h.percentile_ms(0.5), 0);
  for (int us = 1; us <= 1000; ++us) h.record(us);
  EXPECT_EQ(h.count(), 1000u);
  EXPECT_NEAR(h.percentile_ms(0.50), 0.51, 1e-9);  // the 500th sample (500 us) lies in [500, 510)
  EXPECT_NEAR(h.percentile_ms(0.99), 1.0, 1e-9);   // 990 us in [990, 1000): edge 1.0 = max
  EXPECT_NEAR(h.max_ms(), 1.0, 1e-9);
  EXPECT_NEAR(h.mean_ms(), 0.5005, 1e-9);
  h.record(300'000);  // beyond the range: the overflow bin reports the maximum
  EXPECT_NEAR(h.percentile_ms(1.0), 300.0, 1e-9);
  h.reset();
  EXPECT_EQ(h.count(), 0u);
  EXPECT_EQ(h.max_ms(), 0);
}

TEST(LatencyHistogram, NeverUnderstatesAPercentile) {
  LatencyHistogram h;
  for (int i = 0; i < 98; ++i) h.record(2000);
  h.record(7003);
  h.record(9001);
  EXPECT_GE(h.percentile_ms(0.99), 7.003);
  EXPECT_LE(h.percentile_ms(0.99), 7.01);
  EXPECT_NEAR(h.percentile_ms(0.5), 2.01, 1e-9);
}

TEST(ProcessUsage, ReportsThisProcess) {
  const ProcessUsage a = process_usage();
  EXPECT_GT(a.rss_mb, 1.0);
  EXPECT_GE(a.max_rss_mb, a.rss_mb * 0.5);
  // Burn a little CPU: the figure must grow.
  volatile double x = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(30);
  while (std::chrono::steady_clock::now() < until) x = x + 1;
  EXPECT_GT(process_usage().cpu_s, a.cpu_s);
}
