#include <gtest/gtest.h>

#include <cmath>

#include "sphered/io/jsonl.hpp"

using namespace sphered;

namespace {
Measurement sample() {
  Measurement m;
  m.frame.name = "l10_00.png";
  m.frame.sequence = 3;
  m.status = MeasureStatus::ok;
  SphereResult a;
  a.id = 0;
  a.valid = true;
  a.ellipse = {1367.95, 1130.25, 107.2, 107.1, 12.3};
  a.center_px = {1367.9, 1129.99};
  a.position_mm = {3.01, 15.5, 300.0};
  a.edge_points = 812;
  a.fit_rms_px = 0.021;
  a.sigma_px = {0.0012, 0.0015};
  a.sigma_mm = {0.0011, 0.0012, 0.0043};
  SphereResult b = a;
  b.id = 1;
  b.valid = false;
  b.reason = "cut by the image \"border\"";
  m.spheres = {a, b};
  m.distances = {{0, 1, 80.001}};
  m.total_ms = 1.8;
  return m;
}
}  // namespace

TEST(Jsonl, ContractKeysArePresent) {
  const std::string s = to_json_line(sample());
  for (const char* k : {"\"frame\": \"l10_00.png\"", "\"seq\": 3", "\"status\": \"ok\"", "\"spheres\": [", "\"id\": 0",
                        "\"valid\": true", "\"ellipse\": {\"cx\": 1367.950000", "\"a\": 107.200000", "\"angle_deg\": 12.3000",
                        "\"center_px\": {\"u\": 1367.900000, \"v\": 1129.990000}",
                        "\"position_mm\": {\"x\": 3.010000, \"y\": 15.500000, \"z\": 300.000000}",
                        "\"edge_points\": 812", "\"fit_rms_px\": 0.021000",
                        "\"sigma_px\": {\"u\": 0.001200, \"v\": 0.001500}",
                        "\"sigma_mm\": {\"x\": 0.001100, \"y\": 0.001200, \"z\": 0.004300}",
                        "\"distances_mm\": [{\"a\": 0, \"b\": 1, \"d\": 80.001000}]", "\"timing_ms\": {\"total\": 1.800}"})
    EXPECT_NE(s.find(k), std::string::npos) << k << "\n in " << s;
  EXPECT_EQ(s.find('\n'), std::string::npos);
}

TEST(Jsonl, InvalidSphereHasReasonAndNoPosition) {
  const std::string s = to_json_line(sample());
  const auto second = s.find("\"id\": 1");
  ASSERT_NE(second, std::string::npos);
  const std::string tail = s.substr(second);
  EXPECT_NE(tail.find("\"valid\": false, \"reason\": \"cut by the image \\\"border\\\"\""), std::string::npos) << tail;
  EXPECT_EQ(tail.substr(0, tail.find("\"distances_mm\"")).find("position_mm"), std::string::npos) << tail;
  EXPECT_EQ(tail.substr(0, tail.find("\"distances_mm\"")).find("sigma_mm"), std::string::npos) << tail;
}

TEST(Jsonl, ErrorStatusCarriesMessageAndNonFiniteIsNull) {
  Measurement m;
  m.frame.name = "bad\x01.png";
  m.status = MeasureStatus::error;
  m.error = "unreadable or corrupt image file";
  SphereResult r;
  r.fit_rms_px = std::nan("");
  m.spheres.push_back(r);
  const std::string s = to_json_line(m);
  EXPECT_NE(s.find("\"status\": \"error\", \"error\": \"unreadable or corrupt image file\""), std::string::npos) << s;
  EXPECT_NE(s.find("\"frame\": \"bad\\u0001.png\""), std::string::npos) << s;
  EXPECT_NE(s.find("\"fit_rms_px\": null"), std::string::npos) << s;
  EXPECT_EQ(s.find("nan"), std::string::npos) << s;
}
