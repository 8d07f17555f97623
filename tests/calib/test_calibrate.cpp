// The calibration engine on rendered views of the paper's camera.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib_views.hpp"
#include "calib/calibrate.hpp"
#include "app/config.hpp"
#include "sphered/calibration_config.hpp"
#include "sphered/config_section.hpp"

using namespace sphered;
using ::testing::HasSubstr;
using ::testing::Not;

namespace {

std::vector<calib::View> detect(const std::vector<std::string>& paths) {
  std::vector<calib::View> views;
  for (const auto& p : paths) {
    const cv::Mat img = cv::imread(p, cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(img.empty()) << p;
    auto c = calib::detect_corners(img, calibtest::paper_spec());
    EXPECT_FALSE(c.empty()) << p;
    if (!c.empty()) views.push_back({std::filesystem::path(p).filename().string(), std::move(c)});
  }
  return views;
}

void expect_paper_intrinsics(const CameraModel& c, double rel_tol) {
  const CameraModel t = calibtest::paper_camera();
  EXPECT_NEAR(c.fx / t.fx - 1, 0, rel_tol);
  EXPECT_NEAR(c.fy / t.fy - 1, 0, rel_tol);
  EXPECT_NEAR(c.cx / t.cx - 1, 0, rel_tol);
  EXPECT_NEAR(c.cy / t.cy - 1, 0, rel_tol);
}

}  // namespace

TEST(Calibrate, RecoversThePaperCameraFromRenderedViews) {
  const auto& files = calibtest::paper_views();
  const calib::ViewSet set = calib::load_views(files.dir, calibtest::paper_spec());
  EXPECT_EQ(set.images_total, calibtest::kViews);
  EXPECT_TRUE(set.no_board.empty()) << ::testing::PrintToString(set.no_board);
  ASSERT_EQ(set.views.size(), static_cast<std::size_t>(calibtest::kViews));
  EXPECT_EQ(set.image_size, cv::Size(2592, 1944));

  const calib::CalibrationResult r = calib::calibrate_views(set, calibtest::paper_spec(), {});
  const CameraModel t = calibtest::paper_camera();
  const CameraModel& c = r.camera;
  std::printf("recovered: fx %.4f (%+.2e) fy %.4f (%+.2e) cx %.4f (%+.2e) cy %.4f (%+.2e), RMS %.4f px\n", c.fx,
              c.fx / t.fx - 1, c.fy, c.fy / t.fy - 1, c.cx, c.cx / t.cx - 1, c.cy, c.cy / t.cy - 1, r.rms_px);
  std::printf("  k1 %.6f k2 %.6f p1 %.7f p2 %.7f k3 %.6f\n", c.dist[0], c.dist[1], c.dist[2], c.dist[3], c.dist[4]);
  RecordProperty("rms_px", std::to_string(r.rms_px));

  // The acceptance: intrinsics within 0.1 %, RMS <= 0.1 px.
  expect_paper_intrinsics(c, 1e-3);
  EXPECT_LE(r.rms_px, 0.1);
  for (const auto& v : r.views) {
    EXPECT_LE(v.rms_px, 0.1) << v.name;
    EXPECT_FALSE(v.outlier) << v.name;
    EXPECT_TRUE(v.used) << v.name;
  }
  EXPECT_EQ(r.views_used, calibtest::kViews);
  ASSERT_TRUE(c.image_size.has_value());
  EXPECT_EQ(*c.image_size, cv::Size(2592, 1944));

  // The distortion terms, which the spread of views (corners included) makes observable.
  EXPECT_NEAR(c.dist[0], t.dist[0], 0.002);
  EXPECT_NEAR(c.dist[1], t.dist[1], 0.01);
  EXPECT_NEAR(c.dist[2], t.dist[2], 5e-5);
  EXPECT_NEAR(c.dist[3], t.dist[3], 5e-5);
  EXPECT_NEAR(c.dist[4], t.dist[4], 0.02);

  // Standard deviations: positive, and the truth inside a few of them (they
  // are the uncertainty a user is told to trust).
  const std::array<double, 4> got{c.fx, c.fy, c.cx, c.cy}, want{t.fx, t.fy, t.cx, t.cy};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_GT(r.std_intrinsics[i], 0);
    EXPECT_LT(r.std_intrinsics[i], 1.0);
    EXPECT_LT(std::abs(got[i] - want[i]), 5 * r.std_intrinsics[i]) << "intrinsic " << i;
  }
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_GT(r.std_dist[i], 0);
    EXPECT_LT(std::abs(c.dist[i] - t.dist[i]), 5 * r.std_dist[i]) << "distortion term " << i;
  }
  // The set reaches every region and corner: no coverage warnings.
  EXPECT_TRUE(r.coverage.warnings.empty()) << ::testing::PrintToString(r.coverage.warnings);
  EXPECT_GT(r.coverage.radial_reach, 0.75);
}

TEST(Calibrate, ViewFarAboveTheRestIsFlaggedAndRejectedOnRequest) {
  // Twelve good views plus one taken after a refocus (focal length 2 % longer):
  // a realistic mistake that leaves the board perfectly detectable.
  const auto& files = calibtest::paper_views();
  std::vector<std::string> paths(files.paths.begin(), files.paths.begin() + 12);
  std::vector<calib::View> views = detect(paths);
  ASSERT_EQ(views.size(), 12u);
  sim::BoardSceneSpec bad = calibtest::paper_scene(files.poses[2], 2);
  bad.camera.fx *= 1.02;
  bad.camera.fy *= 1.02;
  bad.seed = 77;
  const cv::Mat bad_img = sim::render_checkerboard(bad).image;
  auto bad_corners = calib::detect_corners(bad_img, calibtest::paper_spec());
  ASSERT_FALSE(bad_corners.empty());
  views.insert(views.begin() + 5, {"refocused.png", std::move(bad_corners)});

  calib::CalibrationOptions opt;
  const calib::CalibrationResult kept = calib::calibrate_views(views, {2592, 1944}, calibtest::paper_spec(), opt);
  ASSERT_EQ(kept.views.size(), 13u);
  for (const auto& v : kept.views) {
    EXPECT_EQ(v.outlier, v.name == "refocused.png")
        << v.name << " " << v.rms_px << " (threshold " << kept.outlier_threshold_px << ")";
    EXPECT_TRUE(v.used);
  }
  EXPECT_EQ(kept.views_used, 13);
  EXPECT_THAT(calib::summary(kept), HasSubstr("--reject-outliers"));

  opt.reject_outliers = true;
  const calib::CalibrationResult rejected = calib::calibrate_views(views, {2592, 1944}, calibtest::paper_spec(), opt);
  EXPECT_EQ(rejected.views_used, 12);
  for (const auto& v : rejected.views) {
    EXPECT_EQ(v.used, v.name != "refocused.png") << v.name;
    if (!v.used) {
      EXPECT_GT(v.rms_px, 3 * rejected.rms_px);  // still far off under the final model
    }
  }
  EXPECT_LE(rejected.rms_px, 0.1);
  EXPECT_LT(rejected.rms_px, kept.rms_px);
  expect_paper_intrinsics(rejected.camera, 1e-3);
  EXPECT_THAT(calib::summary(rejected), HasSubstr("OUTLIER (rejected)"));

  // Rejection that would leave too few views is an input error saying how many.
  opt.min_views = 13;
  try {
    calib::calibrate_views(views, {2592, 1944}, calibtest::paper_spec(), opt);
    ADD_FAILURE() << "expected InputError";
  } catch (const calib::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("only 12 remain"));
    EXPECT_THAT(e.what(), HasSubstr("at least 13"));
  }
}

TEST(Calibrate, TooFewViewsIsAnInputErrorSayingHowMany) {
  const auto& files = calibtest::paper_views();
  const std::vector<calib::View> views = detect({files.paths.begin(), files.paths.begin() + 4});
  try {
    calib::calibrate_views(views, {2592, 1944}, calibtest::paper_spec(), {});
    ADD_FAILURE() << "expected InputError";
  } catch (const calib::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("only 4 usable views"));
    EXPECT_THAT(e.what(), HasSubstr("at least 10"));
  }
}

TEST(Calibrate, CoverageNamesTheRegionsAndCornersWithoutViews) {
  // Geometry only: true corners of the spread set, and of its centre views alone.
  const auto& files = calibtest::paper_views();
  std::vector<calib::View> all, centre;
  for (int i = 0; i < calibtest::kViews; ++i) {
    const sim::BoardTruth t = sim::board_truth(calibtest::paper_scene(files.poses[static_cast<std::size_t>(i)], i));
    calib::View v{"v" + std::to_string(i), {}};
    for (const auto& p : t.corners_px) v.corners.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
    if (i % 9 == 8) centre.push_back(v);  // spread_board_poses puts the centre views at 8, 17, 26
    all.push_back(std::move(v));
  }
  const cv::Point2d pp(1344.87, 1010.973);
  const calib::Coverage full = calib::check_coverage(all, {2592, 1944}, pp, {});
  EXPECT_TRUE(full.warnings.empty()) << ::testing::PrintToString(full.warnings);
  for (int n : full.region_views) EXPECT_GE(n, 2);

  const calib::Coverage mid = calib::check_coverage(centre, {2592, 1944}, pp, {});
  ASSERT_EQ(mid.warnings.size(), 2u) << ::testing::PrintToString(mid.warnings);
  EXPECT_THAT(mid.warnings[0], HasSubstr("do not reach the image corners"));
  for (const char* c : {"top-left", "top-right", "bottom-right", "bottom-left"})
    EXPECT_THAT(mid.warnings[0], HasSubstr(c));
  EXPECT_THAT(mid.warnings[1], HasSubstr("fewer than 2 views"));
  int thin = 0;
  for (std::size_t k = 0; k < 9; ++k) {
    const std::string name = std::string(calib::Coverage::kRegionNames[k]) + " (";
    if (mid.region_views[k] < 2) {
      ++thin;
      EXPECT_THAT(mid.warnings[1], HasSubstr(name + std::to_string(mid.region_views[k]) + " view"));
    } else {
      EXPECT_THAT(mid.warnings[1], Not(HasSubstr(", " + name))) << name;
      EXPECT_THAT(mid.warnings[1], Not(HasSubstr(": " + name))) << name;
    }
  }
  EXPECT_GE(thin, 4);  // three central views cannot cover the corner cells twice
  EXPECT_EQ(mid.region_views[4], 3);
  EXPECT_LT(mid.radial_reach, full.radial_reach);
}

TEST(Calibrate, BoardTextIsInnerCornersAndBadTextIsAnInputError) {
  const calib::BoardSpec b = calib::parse_board("10x7", 10);
  EXPECT_EQ(b.cols, 10);
  EXPECT_EQ(b.rows, 7);
  EXPECT_EQ(b.square_mm, 10);
  EXPECT_EQ(calib::to_string(b), "10x7");
  for (const char* bad : {"10", "10x", "x7", "1x7", "10x7x2", "ax7", "10 x 7", "-3x7"})
    EXPECT_THROW(calib::parse_board(bad, 10), calib::InputError) << bad;
  EXPECT_THROW(calib::parse_board("10x7", 0), calib::InputError);
  EXPECT_THROW(calib::parse_board("10x7", -1), calib::InputError);
  try {
    calib::parse_board("11x8", 10);
    calib::parse_board("11", 10);
  } catch (const calib::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("INNER corners"));
  }
}

TEST(Calibrate, OutputFileIsWhatSpheredLoadsWithTheSameNumbers) {
  calib::CalibrationResult r;
  r.camera.fx = 2303.0166314159265, r.camera.fy = 2303.6560271828183;
  r.camera.cx = 1344.9275393347539, r.camera.cy = 1010.9272307468398;
  r.camera.dist = {-0.12296108830840918, 0.1318593183113979, -0.0003891913616863584, -0.0007464352143886314,
                   0.026851503772328006};
  r.camera.image_size = cv::Size(2592, 1944);
  r.board = calibtest::paper_spec();
  r.rms_px = 0.021;
  r.views = {{"a.png", 0.02, false, true}, {"b.png", 0.5, true, false}};
  r.views_used = 1;
  r.images_total = 3;
  r.no_board = {"c.png"};
  r.date = "2026-12-14T00:00:00Z";
  r.coverage.warnings = {"a warning: with a colon"};
  const std::string dir = calibtest::scratch_dir("yaml");
  const std::string cal = dir + "/calibration.yaml";
  calib::write_yaml(cal, r);

  // Through the daemon's own loader, as calibration_file: points at it.
  {
    std::ofstream(dir + "/sphered.yaml") << "calibration_file: calibration.yaml\nsphere:\n  radius_mm: 14\n";
    const Config cfg = load_config(dir + "/sphered.yaml");
    const CameraModel& c = cfg.calibration;
    EXPECT_EQ(c.fx, r.camera.fx);
    EXPECT_EQ(c.fy, r.camera.fy);
    EXPECT_EQ(c.cx, r.camera.cx);
    EXPECT_EQ(c.cy, r.camera.cy);
    for (std::size_t i = 0; i < 5; ++i) EXPECT_EQ(c.dist[i], r.camera.dist[i]) << i;
    ASSERT_TRUE(c.image_size.has_value());
    EXPECT_EQ(*c.image_size, cv::Size(2592, 1944));
  }
  // parse_calibration on the section, strictly: finish() rejects any extra key.
  const YAML::Node doc = YAML::LoadFile(cal);
  ConfigSection s(doc["calibration"], "calibration");
  const CameraModel c = parse_calibration(s);
  EXPECT_NO_THROW(s.finish());
  EXPECT_EQ(c.fx, r.camera.fx);
  // The metadata a person reads.
  const YAML::Node m = doc["metadata"];
  ASSERT_TRUE(m.IsMap());
  EXPECT_EQ(m["board"]["inner_corners"].as<std::string>(), "10x7");
  EXPECT_EQ(m["board"]["square_mm"].as<double>(), 10);
  EXPECT_EQ(m["date"].as<std::string>(), "2026-12-14T00:00:00Z");
  EXPECT_EQ(m["images_read"].as<int>(), 3);
  EXPECT_EQ(m["images_without_board"][0].as<std::string>(), "c.png");
  EXPECT_EQ(m["views_used"].as<int>(), 1);
  EXPECT_DOUBLE_EQ(m["rms_reprojection_px"].as<double>(), 0.021);
  for (const char* k : {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}) EXPECT_TRUE(m["std_dev"][k]) << k;
  ASSERT_EQ(m["views"].size(), 2u);
  EXPECT_EQ(m["views"][1]["image"].as<std::string>(), "b.png");
  EXPECT_TRUE(m["views"][1]["outlier"].as<bool>());
  EXPECT_FALSE(m["views"][1]["used"].as<bool>());
  EXPECT_EQ(m["coverage"]["warnings"][0].as<std::string>(), "a warning: with a colon");
  EXPECT_TRUE(m["coverage"]["region_views"]["top-left"]);
}

TEST(Calibrate, MixedImageSizesAreAnInputErrorNamingTheFiles) {
  const auto& files = calibtest::paper_views();
  const std::string dir = calibtest::scratch_dir("mixed-lib");
  calibtest::link_views(files, dir, 0, 2);
  cv::Mat small;
  cv::resize(cv::imread(files.paths[2], cv::IMREAD_GRAYSCALE), small, {1296, 972}, 0, 0, cv::INTER_AREA);
  cv::imwrite(dir + "/half.png", small);
  try {
    calib::load_views(dir, calibtest::paper_spec());
    ADD_FAILURE() << "expected InputError";
  } catch (const calib::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("differ in size"));
    EXPECT_THAT(e.what(), HasSubstr("1296x972 (1 file): half.png"));
    EXPECT_THAT(e.what(), HasSubstr("2592x1944 (2 files): view_00.png, view_01.png"));
  }
}
