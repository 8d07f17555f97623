#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>

#include "io/jsonl.hpp"

using namespace sphered;
using json = nlohmann::json;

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

// Every line is parsed by an independent JSON parser (nlohmann-json): a
// malformed line fails here, whatever substrings it contains.
json parse(const std::string& line) {
  EXPECT_EQ(line.find('\n'), std::string::npos) << "one line per measurement";
  return json::parse(line);  // throws (fails the test) on malformed JSON
}

TEST(Jsonl, ContractKeysArePresent) {
  const json j = parse(to_json_line(sample()));
  EXPECT_EQ(j.at("frame"), "l10_00.png");
  EXPECT_EQ(j.at("seq"), 3);
  EXPECT_EQ(j.at("status"), "ok");
  ASSERT_EQ(j.at("spheres").size(), 2u);
  const json& a = j["spheres"][0];
  EXPECT_EQ(a.at("id"), 0);
  EXPECT_EQ(a.at("valid"), true);
  EXPECT_DOUBLE_EQ(a.at("ellipse").at("cx").get<double>(), 1367.95);
  EXPECT_DOUBLE_EQ(a.at("ellipse").at("a").get<double>(), 107.2);
  EXPECT_NEAR(a.at("ellipse").at("angle_deg").get<double>(), 12.3, 1e-4);
  EXPECT_DOUBLE_EQ(a.at("center_px").at("u").get<double>(), 1367.9);
  EXPECT_DOUBLE_EQ(a.at("center_px").at("v").get<double>(), 1129.99);
  EXPECT_DOUBLE_EQ(a.at("position_mm").at("x").get<double>(), 3.01);
  EXPECT_DOUBLE_EQ(a.at("position_mm").at("y").get<double>(), 15.5);
  EXPECT_DOUBLE_EQ(a.at("position_mm").at("z").get<double>(), 300.0);
  EXPECT_EQ(a.at("edge_points"), 812);
  EXPECT_DOUBLE_EQ(a.at("fit_rms_px").get<double>(), 0.021);
  ASSERT_EQ(j.at("distances_mm").size(), 1u);
  EXPECT_EQ(j["distances_mm"][0].at("a"), 0);
  EXPECT_EQ(j["distances_mm"][0].at("b"), 1);
  EXPECT_DOUBLE_EQ(j["distances_mm"][0].at("d").get<double>(), 80.001);
  EXPECT_NEAR(j.at("timing_ms").at("total").get<double>(), 1.8, 1e-9);
}

TEST(Jsonl, InvalidSphereHasReasonAndNoPosition) {
  const json j = parse(to_json_line(sample()));
  const json& b = j.at("spheres").at(1);
  EXPECT_EQ(b.at("id"), 1);
  EXPECT_EQ(b.at("valid"), false);
  EXPECT_EQ(b.at("reason"), "cut by the image \"border\"");
  EXPECT_FALSE(b.contains("position_mm")) << b.dump();
}

TEST(Jsonl, ErrorStatusCarriesMessageAndNonFiniteIsNull) {
  Measurement m;
  m.frame.name = "bad\x01.png";
  m.status = MeasureStatus::error;
  m.error = "unreadable or corrupt image file";
  SphereResult r;
  r.fit_rms_px = std::nan("");
  m.spheres.push_back(r);
  const std::string line = to_json_line(m);
  const json j = parse(line);
  EXPECT_EQ(j.at("status"), "error");
  EXPECT_EQ(j.at("error"), "unreadable or corrupt image file");
  EXPECT_EQ(j.at("frame"), "bad\x01.png");  // control character escaped, read back exactly
  EXPECT_TRUE(j.at("spheres").at(0).at("fit_rms_px").is_null()) << line;
}
