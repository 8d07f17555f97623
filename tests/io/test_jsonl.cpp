#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "io/jsonl.hpp"
#include "io/jsonl_writer.hpp"
#include "sphered/log_limit.hpp"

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
  EXPECT_DOUBLE_EQ(a.at("sigma_px").at("u").get<double>(), 0.0012);
  EXPECT_DOUBLE_EQ(a.at("sigma_px").at("v").get<double>(), 0.0015);
  EXPECT_DOUBLE_EQ(a.at("sigma_mm").at("x").get<double>(), 0.0011);
  EXPECT_DOUBLE_EQ(a.at("sigma_mm").at("y").get<double>(), 0.0012);
  EXPECT_DOUBLE_EQ(a.at("sigma_mm").at("z").get<double>(), 0.0043);
  EXPECT_FALSE(a.contains("free_rim")) << "only when part of the rim was excluded";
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
  EXPECT_FALSE(b.contains("sigma_mm")) << b.dump();
  EXPECT_FALSE(b.contains("sigma_px")) << b.dump();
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

// Targets (issue #12): the targets block and a sphere's target, parsed back.
TEST(Jsonl, TargetsBlockWithPoseSigmaAndConventions) {
  Measurement m = sample();
  m.spheres[0].target = 0;
  m.spheres[0].target_sphere = 2;
  TargetResult t;
  t.name = "plate";
  t.valid = true;
  t.spheres_matched = t.spheres_used = 3;
  t.pose.rotation = {0, -1, 0, 1, 0, 0, 0, 0, 1};  // Rz(90 deg)
  t.pose.translation_mm = {1, 2, 400};
  for (int i = 0; i < 6; ++i) t.pose.covariance(i, i) = i < 3 ? std::pow(CV_PI / 180 * 0.01, 2) : 0.0004;
  t.rms_mm = 0.003;
  t.spheres.resize(3);
  t.spheres[0].id = 0, t.spheres[0].used = true, t.spheres[0].residual_mm = {0.003, 0, 0.004},
  t.spheres[0].residual_sigma = 0.5;
  t.scale_error_ppm = 12.5;
  TargetResult u;
  u.name = "other";
  u.reason = "not in view (fewer than 2 spheres match its distances)";
  u.spheres.resize(3);
  m.targets = {t, u};
  const json j = parse(to_json_line(m));
  EXPECT_EQ(j["spheres"][0]["target"], "plate");
  EXPECT_EQ(j["spheres"][0]["target_sphere"], 2);
  EXPECT_FALSE(j["spheres"][1].contains("target"));
  ASSERT_EQ(j["targets"].size(), 2u);
  const json& a = j["targets"][0];
  EXPECT_EQ(a["name"], "plate");
  EXPECT_TRUE(a["valid"]);
  EXPECT_DOUBLE_EQ(a["position_mm"]["z"], 400.0);
  EXPECT_NEAR(a["quaternion"]["w"].get<double>(), std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(a["quaternion"]["z"].get<double>(), std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(a["euler_zyx_deg"]["rz"].get<double>(), 90, 1e-6);
  EXPECT_NEAR(a["sigma"]["position_mm"]["x"].get<double>(), 0.02, 1e-6);
  EXPECT_NEAR(a["sigma"]["rotation_deg"]["z"].get<double>(), 0.01, 1e-6);
  EXPECT_NEAR(a["spheres"][0]["residual_mm"].get<double>(), 0.005, 1e-6);
  EXPECT_EQ(a["spheres"][1]["id"], -1);
  EXPECT_NEAR(a["scale_error_ppm"].get<double>(), 12.5, 1e-9);
  EXPECT_TRUE(a["running_scale_error_ppm"].is_null());
  EXPECT_FALSE(a["scale_alarm"]);
  const json& b = j["targets"][1];
  EXPECT_FALSE(b["valid"]);
  EXPECT_FALSE(b.contains("position_mm"));
  EXPECT_NE(b["reason"].get<std::string>().find("not in view"), std::string::npos);
  // Without targets configured the key is absent (lines unchanged).
  EXPECT_FALSE(parse(to_json_line(sample())).contains("targets"));
}

// With registration: configured the app fills the base-frame fields; without,
// they are NaN and the keys are absent (issue #12, docs/registration.md).
TEST(Jsonl, BaseFramePositionOnlyWhenRegistered) {
  Measurement m = sample();
  EXPECT_FALSE(parse(to_json_line(m))["spheres"][0].contains("position_base_mm"));
  m.spheres[0].position_base_mm = {1200.5, -30.25, 845.125};
  m.spheres[0].sigma_base_mm = {0.031, 0.042, 0.053};
  m.spheres[1].position_base_mm = {1, 2, 3};  // invalid sphere: never published
  const json j = parse(to_json_line(m));
  const json& a = j["spheres"][0];
  EXPECT_DOUBLE_EQ(a.at("position_base_mm").at("x").get<double>(), 1200.5);
  EXPECT_DOUBLE_EQ(a.at("position_base_mm").at("z").get<double>(), 845.125);
  EXPECT_DOUBLE_EQ(a.at("sigma_base_mm").at("y").get<double>(), 0.042);
  EXPECT_FALSE(j["spheres"][1].contains("position_base_mm"));
}

// A target's pose in the robot base frame: its own keys beside the camera
// frame's, only for a valid pose with registration: configured (base_valid).
TEST(Jsonl, TargetBasePoseOnlyWhenRegistered) {
  Measurement m = sample();
  TargetResult t;
  t.name = "plate";
  t.valid = true;
  t.spheres_matched = t.spheres_used = 3;
  t.pose.translation_mm = {1, 2, 400};
  for (int i = 0; i < 6; ++i) t.pose.covariance(i, i) = 1e-6;
  t.spheres.resize(3);
  TargetResult u = t;  // flagged base_valid but its pose is not valid: nothing
  u.name = "other";
  u.valid = false;
  u.base_valid = true;
  m.targets = {t, u};
  {
    const json j = parse(to_json_line(m));
    for (const char* k : {"position_base_mm", "quaternion_base", "euler_zyx_base_deg", "sigma_base"})
      EXPECT_FALSE(j["targets"][0].contains(k)) << k;
  }
  m.targets[0].base_valid = true;
  TargetPose& b = m.targets[0].pose_base;
  b.rotation = {0, -1, 0, 1, 0, 0, 0, 0, 1};  // Rz(90 deg)
  b.translation_mm = {1200.5, -30.25, 845.125};
  for (int i = 0; i < 6; ++i) b.covariance(i, i) = i < 3 ? std::pow(CV_PI / 180 * 0.02, 2) : 0.0025;
  b.covariance(5, 5) = 0.0036;
  const json j = parse(to_json_line(m));
  const json& a = j["targets"][0];
  EXPECT_DOUBLE_EQ(a.at("position_mm").at("z").get<double>(), 400.0);  // the camera frame is unchanged
  EXPECT_DOUBLE_EQ(a.at("position_base_mm").at("x").get<double>(), 1200.5);
  EXPECT_DOUBLE_EQ(a.at("position_base_mm").at("z").get<double>(), 845.125);
  EXPECT_NEAR(a.at("quaternion_base").at("w").get<double>(), std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(a.at("quaternion_base").at("z").get<double>(), std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(a.at("euler_zyx_base_deg").at("rz").get<double>(), 90, 1e-6);
  EXPECT_NEAR(a.at("sigma_base").at("position_mm").at("x").get<double>(), 0.05, 1e-9);
  EXPECT_NEAR(a.at("sigma_base").at("position_mm").at("z").get<double>(), 0.06, 1e-9);
  EXPECT_NEAR(a.at("sigma_base").at("rotation_deg").at("y").get<double>(), 0.02, 1e-6);
  EXPECT_FALSE(a.contains("rms_base_mm"));
  EXPECT_FALSE(j["targets"][1].contains("position_base_mm"));
}

TEST(Jsonl, TraceabilityKeys) {
  Measurement m = sample();
  m.frame.source_frame_id = 70000;                    // beyond 16 bits: the unwrapped id
  m.frame.t_realtime_ns = 1'797'325'901'123'456'789;  // 2026-12-15T09:11:41.123456Z
  const json j = parse(to_json_line(m, 41));
  EXPECT_EQ(j.at("seq"), 41);
  EXPECT_EQ(j.at("frame_seq"), 3);
  EXPECT_EQ(j.at("frame_id"), 70000);
  EXPECT_EQ(j.at("time"), "2026-12-15T09:11:41.123456Z");
  EXPECT_EQ(j.at("run_id"), process_run_id());
  EXPECT_EQ(j.at("run_id").get<std::string>().size(), 36u);
  EXPECT_FALSE(j.at("version").get<std::string>().empty());
  m.frame.name.clear();  // a camera frame: no "frame" key rather than ""
  EXPECT_FALSE(parse(to_json_line(m)).contains("frame"));
  EXPECT_EQ(utc_timestamp(0), "1970-01-01T00:00:00.000000Z");
}

TEST(Jsonl, InvalidUtf8BecomesReplacementCharacter) {
  Measurement m = sample();
  // Latin-1 e-acute, a lone continuation byte, an overlong '/', a surrogate, a
  // truncated 3-byte sequence; valid 2-, 3- and 4-byte sequences kept.
  m.frame.name = "sph\xe9re_\x80_\xc0\xaf_\xed\xa0\x80_\xe2\x82 \xc3\xa9\xe2\x82\xac\xf0\x9f\x99\x82";
  const std::string line = to_json_line(m);
  const json j = parse(line);  // nlohmann rejects invalid UTF-8: parsing is the check
  EXPECT_EQ(j.at("frame"),
            "sph\xef\xbf\xbdre_\xef\xbf\xbd_\xef\xbf\xbd\xef\xbf\xbd_\xef\xbf\xbd\xef\xbf\xbd\xef\xbf\xbd_"
            "\xef\xbf\xbd\xef\xbf\xbd \xc3\xa9\xe2\x82\xac\xf0\x9f\x99\x82");
}

namespace {
std::vector<json> read_jsonl(const std::string& path) {
  std::ifstream in(path);
  std::vector<json> out;
  for (std::string l; std::getline(in, l);) out.push_back(json::parse(l));
  return out;
}
}  // namespace

TEST(JsonlWriter, SeqContinuesAfterReopenAndAPartialLineIsEnded) {
  const std::string dir = ::testing::TempDir() + "jsonl_writer_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/out.jsonl";
  std::filesystem::remove(path);
  {
    JsonlWriter w(path, {});
    EXPECT_EQ(w.next_seq(), 0u);
    for (int i = 0; i < 3; ++i) EXPECT_TRUE(w.write(to_json_line(sample(), w.next_seq())));
  }
  { std::ofstream(path, std::ios::app) << "{\"seq\": 99, \"cut"; }  // a crash mid-line
  {
    JsonlWriter w(path, {});
    EXPECT_EQ(w.next_seq(), 3u) << "continues after the last complete line";
    EXPECT_TRUE(w.write(to_json_line(sample(), w.next_seq())));
  }
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 5u);
  EXPECT_EQ(lines[3], "{\"seq\": 99, \"cut");
  EXPECT_EQ(json::parse(lines[4]).at("seq"), 3);
  std::filesystem::remove_all(dir);
}

TEST(JsonlWriter, RotatesBySizeAndKeepsN) {
  const std::string dir = ::testing::TempDir() + "jsonl_rot_" + std::to_string(::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/out.jsonl";
  const std::size_t line_size = to_json_line(sample(), 100).size() + 1;
  const JsonlRotation rot{3 * line_size + line_size / 2, 2};  // 3 lines a file
  {
    JsonlWriter w(path, rot);
    for (int i = 0; i < 20; ++i) ASSERT_TRUE(w.write(to_json_line(sample(), w.next_seq())));
    EXPECT_GE(w.rotations(), 5u);
  }
  EXPECT_FALSE(std::filesystem::exists(path + ".3"));
  std::vector<json> all;
  for (const char* suffix : {".2", ".1", ""}) {
    const std::string p = path + suffix;
    ASSERT_TRUE(std::filesystem::exists(p)) << p;
    EXPECT_LE(std::filesystem::file_size(p), rot.max_bytes) << p;
    for (auto& j : read_jsonl(p)) all.push_back(j);
  }
  ASSERT_FALSE(all.empty());
  for (std::size_t i = 1; i < all.size(); ++i) EXPECT_EQ(all[i].at("seq"), all[i - 1].at("seq").get<int>() + 1);
  EXPECT_EQ(all.back().at("seq"), 19);
  // A restart after a rotation left the file empty continues from FILE.1.
  std::filesystem::remove(path);
  std::ofstream(path).close();
  JsonlWriter w(path, rot);
  EXPECT_EQ(w.next_seq(), read_jsonl(path + ".1").back().at("seq").get<std::uint64_t>() + 1);
  std::filesystem::remove_all(dir);
}

TEST(LogLimiter, BurstThenSuppressedCountedInTheNextLine) {
  LogLimiter lim(std::chrono::seconds(10), 2);
  const auto t0 = LogLimiter::Clock::now();
  EXPECT_EQ(lim.admit("a", t0), 0u);
  EXPECT_EQ(lim.admit("a", t0), 0u);
  EXPECT_FALSE(lim.admit("a", t0 + std::chrono::seconds(1)));
  EXPECT_FALSE(lim.admit("a", t0 + std::chrono::seconds(2)));
  EXPECT_EQ(lim.admit("b", t0), 0u) << "keys are independent";
  EXPECT_EQ(lim.admit("a", t0 + std::chrono::seconds(11)), 2u);
  EXPECT_EQ(LogLimiter::suffix(2), " (2 similar lines suppressed)");
  EXPECT_EQ(LogLimiter::suffix(0), "");
}
