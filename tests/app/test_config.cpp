#include <gtest/gtest.h>

#include "app/config.hpp"
#include "sphered/error.hpp"
#include "support/config_error.hpp"

using namespace sphered;

namespace {
const char* kMinimal = R"(
calibration:
  camera_matrix: [[2303.012, 0, 1344.870], [0, 2303.633, 1010.973], [0, 0, 1]]
  dist_coeffs: [-0.123, 0.132, -0.000382, -0.000755, 0.027]
  image_size: [2592, 1944]
sphere:
  radius_mm: 14.0
)";
}  // namespace

using sphered::test_support::config_error_of;

TEST(Config, MinimalConfigParsesWithDefaults) {
  Config c = parse_config(kMinimal);
  EXPECT_DOUBLE_EQ(c.calibration.fx, 2303.012);
  EXPECT_DOUBLE_EQ(c.calibration.cy, 1010.973);
  EXPECT_DOUBLE_EQ(c.calibration.dist[0], -0.123);
  EXPECT_DOUBLE_EQ(c.calibration.dist[4], 0.027);
  ASSERT_TRUE(c.calibration.image_size.has_value());
  EXPECT_EQ(c.calibration.image_size->width, 2592);
  EXPECT_DOUBLE_EQ(c.pipeline.radius_mm, 14.0);
  EXPECT_EQ(c.pipeline.edges.op, zernike::Operator::improved);
  EXPECT_EQ(c.pipeline.center_method, CenterMethod::cone);
  EXPECT_EQ(c.camera.backend, Backend::sim);
}

TEST(Config, UnknownKeyNamesTheKey) {
  const std::string msg = config_error_of(std::string(kMinimal) + "sphere_radius: 3\n");
  EXPECT_NE(msg.find("'sphere_radius'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unknown key"), std::string::npos) << msg;
}

TEST(Config, NestedUnknownKeyHasFullPath) {
  const std::string msg = config_error_of(std::string(kMinimal) + "edges:\n  operater: classic\n");
  EXPECT_NE(msg.find("'edges.operater'"), std::string::npos) << msg;
}

TEST(Config, OutOfRangeNamesKeyValueAndRule) {
  std::string y = kMinimal;
  y.replace(y.find("radius_mm: 14.0"), 15, "radius_mm: -3");
  const std::string msg = config_error_of(y);
  EXPECT_NE(msg.find("sphere.radius_mm"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("in [0.1, 1000]"), std::string::npos) << msg;
}

TEST(Config, WrongTypeIsRejected) {
  const std::string msg = config_error_of(std::string(kMinimal) + "edges:\n  min_contrast: lots\n");
  EXPECT_NE(msg.find("edges.min_contrast"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'lots'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("must be a number"), std::string::npos) << msg;
}

TEST(Config, BadChoiceListsAllowedValues) {
  const std::string msg = config_error_of(std::string(kMinimal) + "geometry:\n  center_method: magic\n");
  EXPECT_NE(msg.find("cone | vieta | tangent | ellipse_centre"), std::string::npos) << msg;
}

TEST(Config, CameraMatrixShapeChecked) {
  std::string y = kMinimal;
  y.replace(y.find("[0, 0, 1]]"), 10, "[0, 0]]");
  const std::string msg = config_error_of(y);
  EXPECT_NE(msg.find("calibration.camera_matrix"), std::string::npos) << msg;
  EXPECT_NE(msg.find("3x3"), std::string::npos) << msg;
}

TEST(Config, CalibrationRequiredExactlyOnce) {
  EXPECT_NE(config_error_of("sphere:\n  radius_mm: 14\n").find("calibration"), std::string::npos);
  EXPECT_NE(config_error_of(std::string(kMinimal) + "calibration_file: x.yaml\n").find("exactly one"),
            std::string::npos);
}

TEST(Config, RadiusRequired) {
  const std::string msg = config_error_of(R"(
calibration:
  camera_matrix: [[1000, 0, 500], [0, 1000, 400], [0, 0, 1]]
)");
  EXPECT_NE(msg.find("sphere.radius_mm"), std::string::npos) << msg;
  EXPECT_NE(msg.find("required"), std::string::npos) << msg;
}

TEST(Config, YamlSyntaxErrorHasLine) {
  const std::string msg = config_error_of("calibration: [\n  oops: {\n");
  EXPECT_NE(msg.find("line"), std::string::npos) << msg;
}

// yaml-cpp 0.7's LoadAll() never returns on these (found by fuzz_config): each
// must be a prompt syntax error naming the place, never a hung start-up.
TEST(Config, StrayTopLevelCommaIsASyntaxErrorNotAHang) {
  for (const char* text : {",", " ,", ",aM\n  x: 1\n", "# comment\n,\n"}) {
    const std::string msg = config_error_of(text);
    EXPECT_NE(msg.find("YAML syntax error at line"), std::string::npos) << text << " -> " << msg;
    EXPECT_NE(msg.find("','"), std::string::npos) << text << " -> " << msg;
  }
  const std::string msg = config_error_of(std::string(kMinimal) + "---\n,\n");
  EXPECT_NE(msg.find("a second YAML document"), std::string::npos) << msg;
}

TEST(Config, MissingCalibrationFileNamesPath) {
  const std::string msg = config_error_of("calibration_file: /nonexistent/cal.yaml\nsphere:\n  radius_mm: 14\n");
  EXPECT_NE(msg.find("/nonexistent/cal.yaml"), std::string::npos) << msg;
  // ... and says how to make one (the shipped real-camera config points at it).
  EXPECT_NE(msg.find("sphered-calibrate --images DIR --board COLSxROWS --square-mm MM --output /nonexistent/cal.yaml"),
            std::string::npos)
      << msg;
}

TEST(Config, CandidateThinningAndProfileReachKeys) {
  const Config c = parse_config(std::string(kMinimal) + "edges:\n  max_candidates: 0\n  profile_reach_px: 9.5\n");
  EXPECT_EQ(c.pipeline.max_candidates, 0);
  EXPECT_DOUBLE_EQ(c.pipeline.profile_reach_px, 9.5);
  const Config d = parse_config(kMinimal);
  EXPECT_EQ(d.pipeline.max_candidates, 2000);
  EXPECT_DOUBLE_EQ(d.pipeline.profile_reach_px, 0.0);
  const std::string msg = config_error_of(std::string(kMinimal) + "edges:\n  max_candidates: -5\n");
  EXPECT_NE(msg.find("edges.max_candidates"), std::string::npos) << msg;
  EXPECT_NE(msg.find("-5"), std::string::npos) << msg;
  const std::string msg2 = config_error_of(std::string(kMinimal) + "edges:\n  profile_reach_px: 100\n");
  EXPECT_NE(msg2.find("edges.profile_reach_px"), std::string::npos) << msg2;
  const std::string msg3 = config_error_of(std::string(kMinimal) + "edges:\n  profile_reach_px: 2.5\n");
  EXPECT_NE(msg3.find("edges.profile_reach_px"), std::string::npos) << msg3;
  EXPECT_NE(msg3.find("2.5"), std::string::npos) << msg3;
  EXPECT_NE(msg3.find("[4, 40]"), std::string::npos) << msg3;
}

namespace {
const char* kCal = R"(
calibration:
  camera_matrix: [[2303.012, 0, 1344.870], [0, 2303.633, 1010.973], [0, 0, 1]]
  image_size: [2592, 1944]
)";
}  // namespace

TEST(Config, SearchRoiAndExpectedRangeParse) {
  Config c = parse_config(std::string(kCal) + R"(
sphere:
  radius_mm: 14
  expected_range_mm: [250, 350]
segmentation:
  search_roi: [[100, 200, 800, 600], [1200, 0, 400, 400]]
  edge_search: always
  min_rim_fraction: 0.6
)");
  EXPECT_DOUBLE_EQ(c.pipeline.expected_zmin_mm, 250);
  EXPECT_DOUBLE_EQ(c.pipeline.expected_zmax_mm, 350);
  ASSERT_EQ(c.pipeline.segment.search_rects.size(), 2u);
  EXPECT_EQ(c.pipeline.segment.search_rects[1], cv::Rect(1200, 0, 400, 400));
  EXPECT_EQ(c.pipeline.segment.edge_search, EdgeSearch::always);
  EXPECT_DOUBLE_EQ(c.pipeline.segment.min_rim_fraction, 0.6);
  // One rectangle may be given flat.
  Config one =
      parse_config(std::string(kCal) + "sphere: {radius_mm: 14}\nsegmentation: {search_roi: [0, 0, 64, 64]}\n");
  ASSERT_EQ(one.pipeline.segment.search_rects.size(), 1u);
  // Defaults: no ROI, no range, edges after a failed fast path.
  Config d = parse_config(std::string(kCal) + "sphere: {radius_mm: 14}\n");
  EXPECT_TRUE(d.pipeline.segment.search_rects.empty());
  EXPECT_TRUE(d.pipeline.segment.search_mask.empty());
  EXPECT_EQ(d.pipeline.expected_zmax_mm, 0);
  EXPECT_EQ(d.pipeline.segment.edge_search, EdgeSearch::automatic);
}

TEST(Config, BadSearchRoiAndRangeNameKeyValueAndRule) {
  const auto err = [](const std::string& body) { return config_error_of(std::string(kCal) + body); };
  std::string msg = err("sphere: {radius_mm: 14, expected_range_mm: [350, 250]}\n");
  EXPECT_NE(msg.find("sphere.expected_range_mm"), std::string::npos) << msg;
  EXPECT_NE(msg.find("zmin < zmax"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14, expected_range_mm: [10, 250]}\n");  // zmin inside the sphere
  EXPECT_NE(msg.find("sphere.radius_mm < zmin"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14, expected_range_mm: [250]}\n");
  EXPECT_NE(msg.find("sphere.expected_range_mm"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14}\nsegmentation: {search_roi: [0, 0, 4, 64]}\n");
  EXPECT_NE(msg.find("segmentation.search_roi"), std::string::npos) << msg;
  EXPECT_NE(msg.find("width and height >= 8"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14}\nsegmentation: {search_roi: [[2500, 0, 400, 400]]}\n");
  EXPECT_NE(msg.find("inside calibration.image_size"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14}\nsegmentation: {search_roi: [1.5, 0, 40, 40]}\n");
  EXPECT_NE(msg.find("segmentation.search_roi"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14}\nsegmentation: {search_roi: no_such_mask.png}\n");
  EXPECT_NE(msg.find("no_such_mask.png"), std::string::npos) << msg;
  EXPECT_NE(msg.find("mask image must exist"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14}\nsegmentation: {edge_search: sometimes}\n");
  EXPECT_NE(msg.find("segmentation.edge_search"), std::string::npos) << msg;
  msg = err("sphere: {radius_mm: 14}\nsegmentation: {min_rim_fraction: 0.05}\n");
  EXPECT_NE(msg.find("segmentation.min_rim_fraction"), std::string::npos) << msg;
}

TEST(Config, UncertaintyAndOcclusionKeys) {
  Config d = parse_config(kMinimal);
  EXPECT_DOUBLE_EQ(d.pipeline.max_sigma_mm, 1.0);
  EXPECT_DOUBLE_EQ(d.pipeline.min_free_rim, 0.6);
  std::string y = kMinimal;
  y.replace(y.find("radius_mm: 14.0"), 15, "radius_mm: 14.0\n  max_sigma_mm: 0.02\n  min_free_rim: 0.7");
  Config c = parse_config(y);
  EXPECT_DOUBLE_EQ(c.pipeline.max_sigma_mm, 0.02);
  EXPECT_DOUBLE_EQ(c.pipeline.min_free_rim, 0.7);
  std::string bad = kMinimal;
  bad.replace(bad.find("radius_mm: 14.0"), 15, "radius_mm: 14.0\n  max_sigma_mm: 0");
  const std::string msg = config_error_of(bad);
  EXPECT_NE(msg.find("sphere.max_sigma_mm"), std::string::npos) << msg;
  bad = kMinimal;
  bad.replace(bad.find("radius_mm: 14.0"), 15, "radius_mm: 14.0\n  min_free_rim: 0.3");
  EXPECT_NE(config_error_of(bad).find("sphere.min_free_rim"), std::string::npos);
}

// registration: (issue #12; the rules themselves: tests/registration/test_registration_config.cpp).
TEST(Config, RegistrationBlockIsParsedAndChecked) {
  EXPECT_FALSE(parse_config(kMinimal).registration.enabled);
  const std::string block =
      "registration:\n  rotation: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]\n  translation_mm: [1000, 200, 50]\n"
      "  sigma_rotation_deg: [0.01, 0.01, 0.02]\n  sigma_translation_mm: [0.05, 0.05, 0.1]\n";
  const Config c = parse_config(std::string(kMinimal) + block);
  ASSERT_TRUE(c.registration.enabled);
  EXPECT_DOUBLE_EQ(c.registration.R(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(c.registration.t_mm.x(), 1000.0);
  const std::string msg = config_error_of(std::string(kMinimal) + "registration:\n  translation_mm: [1, 2]\n");
  EXPECT_NE(msg.find("registration.rotation"), std::string::npos) << msg;
}

TEST(Config, RegistrationCaptureNeedsModbus) {
  const std::string msg = config_error_of(std::string(kMinimal) + "output:\n  registration_capture: /tmp/cap\n");
  EXPECT_NE(msg.find("key 'output.registration_capture' = '/tmp/cap': needs modbus.enabled: true"), std::string::npos)
      << msg;
  const Config c =
      parse_config(std::string(kMinimal) + "output:\n  registration_capture: /tmp/cap\nmodbus:\n  enabled: true\n");
  EXPECT_EQ(c.output.registration_capture, "/tmp/cap");
}
