// http.* keys and the Prometheus text, without a server.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "http/http_config.hpp"
#include "http/metrics.hpp"
#include "sphered/config_section.hpp"
#include "sphered/error.hpp"

namespace sphered {
namespace {

HttpConfig parse(const std::string& text) {
  ConfigSection s(YAML::Load(text), "http");
  return parse_http_config(s);
}

TEST(HttpConfig, DefaultsBindLoopback) {
  const HttpConfig h = parse("{}");
  EXPECT_FALSE(h.enabled);
  EXPECT_EQ(h.listen, "127.0.0.1");
  EXPECT_TRUE(h.allow.empty());
}

TEST(HttpConfig, BadValuesNameKeyAndRule) {
  try {
    parse("{listen: example.org}");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("http.listen"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse("{allow: [10.0.0.0/33]}"), ConfigError);
  EXPECT_THROW(parse("{threads: 0}"), ConfigError);
  EXPECT_THROW(parse("{frame_rate_hz: 100}"), ConfigError);
  EXPECT_THROW(parse("{nonsense: 1}"), ConfigError);
  EXPECT_EQ(parse("{allow: [10.1.0.0/16, '::1']}").allow.size(), 2u);
}

TEST(HttpMetrics, HistogramIsCumulativeAndCounted) {
  ResultMetrics rm;
  PublishedResult r;
  r.measurement.status = MeasureStatus::ok;
  r.measurement.total_ms = 3;  // 0.003 s: in le=0.005
  r.latency_us = 4000;
  rm.on_result(r);
  r.measurement.total_ms = 30;
  rm.on_result(r);
  MetricsInput in;
  const std::string t = render_metrics(in, rm);
  EXPECT_NE(t.find("sphered_processing_seconds_bucket{le=\"0.002\"} 0\n"), std::string::npos) << t;
  EXPECT_NE(t.find("sphered_processing_seconds_bucket{le=\"0.005\"} 1\n"), std::string::npos);
  EXPECT_NE(t.find("sphered_processing_seconds_bucket{le=\"0.05\"} 2\n"), std::string::npos);
  EXPECT_NE(t.find("sphered_processing_seconds_count 2\n"), std::string::npos);
  EXPECT_NE(t.find("# TYPE sphered_frames_received_total counter"), std::string::npos);
}

TEST(HttpMetrics, LastErrorsRecordChangesOnly) {
  ResultMetrics rm;
  PublishedResult r;
  r.measurement.status = MeasureStatus::error;
  r.measurement.error = "frame corrupt";
  for (int i = 0; i < 5; ++i) rm.on_result(r);
  r.measurement.status = MeasureStatus::ok;
  r.measurement.error.clear();
  rm.on_result(r);
  r.measurement.status = MeasureStatus::error;
  r.measurement.error = "frame corrupt";
  rm.on_result(r);
  EXPECT_EQ(rm.last_errors().size(), 2u);
}

}  // namespace
}  // namespace sphered
