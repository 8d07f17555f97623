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

TEST(HttpMetrics, ModbusCountersByFunctionAndExceptionCode) {
  ResultMetrics rm;
  MetricsInput in;
  in.modbus_enabled = true;
  in.modbus_requests_by_fc = {{0x04, 12}, {0x06, 3}, {0x2B, 1}, {0x83, 1}};
  in.modbus_exceptions_by_fc = {{{0x06, 0x02}, 2}, {{0x06, 0x03}, 1}, {{0x83, 0x01}, 1}};
  const std::string t = render_metrics(in, rm);
  const std::string requests =
      "# HELP sphered_modbus_requests_total Modbus requests answered, by the request's function code.\n"
      "# TYPE sphered_modbus_requests_total counter\n"
      "sphered_modbus_requests_total{function=\"0x04\"} 12\n"
      "sphered_modbus_requests_total{function=\"0x06\"} 3\n"
      "sphered_modbus_requests_total{function=\"0x2B\"} 1\n"
      "sphered_modbus_requests_total{function=\"0x83\"} 1\n"
      "# HELP sphered_modbus_exceptions_total ";
  EXPECT_NE(t.find(requests), std::string::npos) << t;
  const std::string exceptions =
      "# TYPE sphered_modbus_exceptions_total counter\n"
      "sphered_modbus_exceptions_total{function=\"0x06\",exception=\"0x02\"} 2\n"
      "sphered_modbus_exceptions_total{function=\"0x06\",exception=\"0x03\"} 1\n"
      "sphered_modbus_exceptions_total{function=\"0x83\",exception=\"0x01\"} 1\n"
      "# HELP ";
  EXPECT_NE(t.find(exceptions), std::string::npos) << t;
}

TEST(HttpMetrics, ModbusFamiliesWithoutRequestsHaveNoSamples) {
  // No request yet (or Modbus off): the families are declared, no series is
  // invented (an unlabelled 0 would vanish once labelled series appear).
  ResultMetrics rm;
  const std::string t = render_metrics(MetricsInput{}, rm);
  EXPECT_NE(t.find("# TYPE sphered_modbus_requests_total counter\n# HELP sphered_modbus_exceptions_total"),
            std::string::npos)
      << t;
  EXPECT_NE(t.find("# TYPE sphered_modbus_exceptions_total counter\n# HELP sphered_http_requests_total"),
            std::string::npos)
      << t;
  EXPECT_EQ(t.find("\nsphered_modbus_requests_total"), std::string::npos);
  EXPECT_EQ(modbus_code(0x2B), "0x2B");
  EXPECT_EQ(modbus_code(4), "0x04");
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
