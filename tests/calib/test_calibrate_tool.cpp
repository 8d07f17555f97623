// sphered-calibrate as a user runs it: a process, its exit code, its stdout,
// its stderr and the file it writes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "calib_views.hpp"
#include "app/config.hpp"
#include "support/tool_run.hpp"

using namespace sphered;
using ::testing::HasSubstr;
using ::testing::Not;
namespace fs = std::filesystem;

namespace {

using test_support::ToolRun;

ToolRun run_tool(const std::string& args, const std::string& scratch) {
  return test_support::run_tool(SPHERED_CALIBRATE_EXE, args, scratch);
}

std::string common_args(const std::string& images, const std::string& output) {
  return "--images '" + images + "' --board 10x7 --square-mm 10 --output '" + output + "'";
}

}  // namespace

TEST(CalibrateTool, CalibratesAFolderIntoAFileTheDaemonLoads) {
  const auto& files = calibtest::paper_views();
  const std::string dir = calibtest::scratch_dir("tool-ok");
  const std::string cal = dir + "/calibration.yaml", preview = dir + "/preview.png";
  const ToolRun r = run_tool(common_args(files.dir, cal) + " --undistort-preview '" + preview + "'", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("RMS reprojection error"));
  EXPECT_THAT(r.out, HasSubstr("fx = "));
  EXPECT_THAT(r.out, HasSubstr("view_29.png"));
  EXPECT_THAT(r.out, Not(HasSubstr("WARNING")));

  std::ofstream(dir + "/sphered.yaml") << "calibration_file: calibration.yaml\nsphere:\n  radius_mm: 14\n";
  const Config cfg = load_config(dir + "/sphered.yaml");
  const CameraModel t = calibtest::paper_camera();
  const CameraModel& c = cfg.calibration;
  EXPECT_NEAR(c.fx / t.fx, 1, 1e-3);
  EXPECT_NEAR(c.fy / t.fy, 1, 1e-3);
  EXPECT_NEAR(c.cx / t.cx, 1, 1e-3);
  EXPECT_NEAR(c.cy / t.cy, 1, 1e-3);
  ASSERT_TRUE(c.image_size.has_value());
  EXPECT_EQ(*c.image_size, cv::Size(2592, 1944));

  const YAML::Node m = YAML::LoadFile(cal)["metadata"];
  EXPECT_LE(m["rms_reprojection_px"].as<double>(), 0.1);
  EXPECT_EQ(m["views_used"].as<int>(), calibtest::kViews);
  EXPECT_EQ(m["images_read"].as<int>(), calibtest::kViews);
  EXPECT_EQ(m["views"].size(), static_cast<std::size_t>(calibtest::kViews));
  EXPECT_EQ(m["board"]["inner_corners"].as<std::string>(), "10x7");
  EXPECT_FALSE(m["date"].as<std::string>().empty());
  EXPECT_GT(m["std_dev"]["fx"].as<double>(), 0);
  EXPECT_EQ(m["coverage"]["warnings"].size(), 0u);

  const cv::Mat p = cv::imread(preview, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(p.empty());
  EXPECT_EQ(p.size(), cv::Size(2592, 1944));
  EXPECT_THAT(r.out, HasSubstr("view_00.png undistorted"));
}

TEST(CalibrateTool, ImagesWithoutABoardAreListedByNameAndSkipped) {
  const auto& files = calibtest::paper_views();
  const std::string dir = calibtest::scratch_dir("tool-noboard"), img = dir + "/img";
  fs::create_directories(img);
  calibtest::link_views(files, img, 0, 11);
  cv::Mat grey(1944, 2592, CV_8UC1, cv::Scalar(90));
  cv::imwrite(img + "/lens_cap.png", grey);
  // A board half out of the frame: a detector must not accept part of it.
  sim::BoardPose off = files.poses[4];
  off.t[0] += 120;
  cv::imwrite(img + "/cut_off.png", sim::render_checkerboard(calibtest::paper_scene(off, 99)).image);
  std::ofstream(img + "/notes.txt") << "not an image\n";

  const ToolRun r = run_tool(common_args(img, dir + "/cal.yaml"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("lens_cap.png: no board found"));
  EXPECT_THAT(r.err, HasSubstr("cut_off.png: no board found"));
  EXPECT_THAT(r.out, HasSubstr("no board found (skipped): cut_off.png, lens_cap.png"));
  const YAML::Node m = YAML::LoadFile(dir + "/cal.yaml")["metadata"];
  ASSERT_EQ(m["images_without_board"].size(), 2u);
  EXPECT_EQ(m["images_without_board"][0].as<std::string>(), "cut_off.png");
  EXPECT_EQ(m["images_without_board"][1].as<std::string>(), "lens_cap.png");
  EXPECT_EQ(m["images_read"].as<int>(), 13);
  EXPECT_EQ(m["views_used"].as<int>(), 11);
}

TEST(CalibrateTool, TooFewUsableViewsExitsTwoSayingHowMany) {
  const auto& files = calibtest::paper_views();
  const std::string dir = calibtest::scratch_dir("tool-few"), img = dir + "/img";
  fs::create_directories(img);
  calibtest::link_views(files, img, 0, 4);
  cv::imwrite(img + "/blank.png", cv::Mat(1944, 2592, CV_8UC1, cv::Scalar(200)));
  const ToolRun r = run_tool(common_args(img, dir + "/cal.yaml"), dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("only 4 usable views"));
  EXPECT_THAT(r.err, HasSubstr("at least 10"));
  EXPECT_THAT(r.err, HasSubstr("blank.png: no board found"));
  EXPECT_FALSE(fs::exists(dir + "/cal.yaml"));
  // --min-views lowers the bar (a quick check calibration).
  const ToolRun ok = run_tool(common_args(img, dir + "/cal.yaml") + " --min-views 4", dir);
  EXPECT_EQ(ok.code, 0) << ok.err;
}

TEST(CalibrateTool, MixedImageSizesExitTwoNamingTheFiles) {
  const auto& files = calibtest::paper_views();
  const std::string dir = calibtest::scratch_dir("tool-mixed"), img = dir + "/img";
  fs::create_directories(img);
  calibtest::link_views(files, img, 0, 3);
  cv::Mat small;
  cv::resize(cv::imread(files.paths[3], cv::IMREAD_GRAYSCALE), small, {1296, 972}, 0, 0, cv::INTER_AREA);
  cv::imwrite(img + "/binned.png", small);
  const ToolRun r = run_tool(common_args(img, dir + "/cal.yaml"), dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("images differ in size"));
  EXPECT_THAT(r.err, HasSubstr("1296x972 (1 file): binned.png"));
  EXPECT_THAT(r.err, HasSubstr("2592x1944 (3 files): view_00.png, view_01.png, view_02.png"));
  EXPECT_FALSE(fs::exists(dir + "/cal.yaml"));
}

TEST(CalibrateTool, RejectOutliersDropsTheViewAndSaysSo) {
  const auto& files = calibtest::paper_views();
  const std::string dir = calibtest::scratch_dir("tool-outlier"), img = dir + "/img";
  fs::create_directories(img);
  calibtest::link_views(files, img, 0, 12);
  sim::BoardSceneSpec bad = calibtest::paper_scene(files.poses[2], 2);
  bad.camera.fx *= 1.02;
  bad.camera.fy *= 1.02;
  cv::imwrite(img + "/refocused.png", sim::render_checkerboard(bad).image);

  const ToolRun kept = run_tool(common_args(img, dir + "/kept.yaml"), dir);
  ASSERT_EQ(kept.code, 0) << kept.err;
  EXPECT_THAT(kept.out, HasSubstr("OUTLIER (kept; --reject-outliers drops it)"));

  const ToolRun r = run_tool(common_args(img, dir + "/cal.yaml") + " --reject-outliers", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("OUTLIER (rejected)"));
  const YAML::Node m = YAML::LoadFile(dir + "/cal.yaml")["metadata"];
  EXPECT_EQ(m["views_used"].as<int>(), 12);
  bool seen = false;
  for (const auto& v : m["views"]) {
    if (v["image"].as<std::string>() != "refocused.png") continue;
    seen = true;
    EXPECT_TRUE(v["outlier"].as<bool>());
    EXPECT_FALSE(v["used"].as<bool>());
  }
  EXPECT_TRUE(seen);
}

TEST(CalibrateTool, CommandLineProblemsExitTwoWithAMessage) {
  const std::string dir = calibtest::scratch_dir("tool-args");
  const ToolRun help = run_tool("--help", dir);
  EXPECT_EQ(help.code, 0);
  EXPECT_THAT(help.out, HasSubstr("INNER corners"));
  EXPECT_THAT(help.out, HasSubstr("--board 10x7"));

  const ToolRun missing = run_tool("--images . --square-mm 10 --output x.yaml", dir);
  EXPECT_EQ(missing.code, 2);
  EXPECT_THAT(missing.err, HasSubstr("--board"));

  const ToolRun board = run_tool("--images '" + dir + "' --board 10 --square-mm 10 --output x.yaml", dir);
  EXPECT_EQ(board.code, 2);
  EXPECT_THAT(board.err, HasSubstr("INNER corners"));

  const ToolRun nodir = run_tool(common_args(dir + "/does-not-exist", dir + "/x.yaml"), dir);
  EXPECT_EQ(nodir.code, 2);
  EXPECT_THAT(nodir.err, HasSubstr("not a directory"));

  fs::create_directories(dir + "/empty");
  const ToolRun empty = run_tool(common_args(dir + "/empty", dir + "/x.yaml"), dir);
  EXPECT_EQ(empty.code, 2);
  EXPECT_THAT(empty.err, HasSubstr("no images"));

  const ToolRun unknown = run_tool(common_args(dir, dir + "/x.yaml") + " --frobnicate", dir);
  EXPECT_EQ(unknown.code, 2);
  EXPECT_THAT(unknown.err, HasSubstr("unknown argument '--frobnicate'"));

  const ToolRun outdir = run_tool(common_args(dir, dir + "/no/such/dir/x.yaml"), dir);
  EXPECT_EQ(outdir.code, 2);
  EXPECT_THAT(outdir.err, HasSubstr("does not exist"));

  const ToolRun square = run_tool("--images . --board 10x7 --square-mm ten --output x.yaml", dir);
  EXPECT_EQ(square.code, 2);
  EXPECT_THAT(square.err, HasSubstr("--square-mm"));
}
