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
  EXPECT_EQ(c.camera.backend, "sim");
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
  EXPECT_NE(config_error_of(std::string(kMinimal) + "calibration_file: x.yaml\n").find("exactly one"), std::string::npos);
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
