#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "sphered/error.hpp"
#include "app/replay.hpp"
#include "sim/renderer.hpp"
#include "support/temp_dir.hpp"

using namespace sphered;
namespace fs = std::filesystem;

namespace {

struct TempDir : test_support::TempDir {
  TempDir() : test_support::TempDir("sphered-replay") {}
};

Config config() {
  Config c;
  c.calibration = sim::paper_camera();
  c.pipeline.radius_mm = 14;
  return c;
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> v;
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

}  // namespace

TEST(Replay, FramesInLexicographicOrderOneLineEachAndBadFilesDoNotStopTheRun) {
  TempDir d;
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.spheres = {{{-40, 10, 300}, 14}, {{40, 10, 300}, 14}};
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 1;
  const cv::Mat img = sim::render_spheres(s).image;
  ASSERT_TRUE(cv::imwrite((d.path / "b_frame.png").string(), img));
  ASSERT_TRUE(cv::imwrite((d.path / "a_frame.pgm").string(), img));
  ASSERT_TRUE(cv::imwrite((d.path / "d_small.png").string(), cv::Mat(100, 100, CV_8UC1, cv::Scalar(0))));
  // The daemon decodes PNG and PGM/PPM only (io/image_decode.hpp): a TIFF is an error line, not a skip.
  ASSERT_TRUE(cv::imwrite((d.path / "f_frame.tiff").string(), img));
  ASSERT_TRUE(cv::imwrite((d.path / "e_empty.pgm").string(), cv::Mat(1944, 2592, CV_8UC1, cv::Scalar(30))));
  { std::ofstream((d.path / "c_corrupt.png").string()) << "not a png at all"; }
  { std::ofstream((d.path / "notes.txt").string()) << "ignored"; }

  const fs::path out = d.path / "out.jsonl";
  EXPECT_EQ(run_replay(config(), {d.path.string(), out.string(), ""}), 0);
  const auto lines = lines_of(out);
  ASSERT_EQ(lines.size(), 6u);
  // Key order: seq, time, frame, frame_id, frame_seq, run_id, version, status (docs/output.md).
  const auto head = [](const std::string& line) { return line.substr(0, line.find(", \"time\"")); };
  const auto after_version = [](const std::string& line) { return line.substr(line.find("\"status\"")); };
  EXPECT_EQ(head(lines[0]), "{\"seq\": 0") << lines[0];
  EXPECT_NE(lines[0].find("\"frame\": \"a_frame.pgm\", \"frame_id\": 0,"), std::string::npos) << lines[0];
  EXPECT_EQ(after_version(lines[0]).rfind("\"status\": \"ok\"", 0), 0u) << lines[0];
  EXPECT_EQ(head(lines[1]), "{\"seq\": 1") << lines[1];
  EXPECT_NE(lines[1].find("\"frame\": \"b_frame.png\", \"frame_id\": 1,"), std::string::npos) << lines[1];
  EXPECT_EQ(after_version(lines[1]).rfind("\"status\": \"ok\"", 0), 0u) << lines[1];
  EXPECT_EQ(head(lines[2]), "{\"seq\": 2") << lines[2];
  EXPECT_NE(lines[2].find("\"frame\": \"c_corrupt.png\", \"frame_id\": 2,"), std::string::npos) << lines[2];
  EXPECT_EQ(after_version(lines[2]).rfind("\"status\": \"error\", \"error\": \"not a PNG", 0), 0u) << lines[2];
  // The calibration's size is checked from the file header, before decoding.
  EXPECT_NE(lines[3].find("\"status\": \"error\", \"error\": \"wrong frame size 100x100 (from the file header)"),
            std::string::npos)
      << lines[3];
  EXPECT_NE(lines[4].find("\"status\": \"no_sphere\""), std::string::npos) << lines[4];
  EXPECT_NE(lines[5].find("\"error\": \"unsupported image format TIFF"), std::string::npos) << lines[5];
  for (std::size_t i : {0u, 1u}) {
    const auto at = lines[i].find("\"distances_mm\": [{\"a\": 0, \"b\": 1, \"d\": ");
    ASSERT_NE(at, std::string::npos) << lines[i];
    const double dist = std::strtod(lines[i].c_str() + at + 39, nullptr);
    EXPECT_NEAR(dist, 80.0, 0.02) << lines[i];
  }
}

TEST(Replay, MissingDirectoryAndUnwritableOutputAreStartupErrors) {
  EXPECT_THROW(run_replay(config(), {"/nonexistent/frames", "", ""}), StartupError);
  TempDir d;
  EXPECT_THROW(run_replay(config(), {d.path.string(), "/nonexistent/dir/out.jsonl", ""}), StartupError);
}

// With registration: the replay publishes each valid sphere in the robot base
// frame too (R x + t of the camera-frame position; issue #12).
TEST(Replay, RegistrationAddsBaseFramePositions) {
  TempDir d;
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.spheres = {{{-40, 10, 300}, 14}};
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 1;
  ASSERT_TRUE(cv::imwrite((d.path / "f.png").string(), sim::render_spheres(s).image));
  Config c = config();
  c.registration.enabled = true;
  c.registration.R << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // Rz(90): camera x -> base y
  c.registration.t_mm = Eigen::Vector3d(1000, 200, 50);
  c.registration.covariance.diagonal() << 1e-8, 1e-8, 1e-8, 0.01, 0.01, 0.01;
  const fs::path out = d.path / "out.jsonl";
  ASSERT_EQ(run_replay(c, {d.path.string(), out.string(), ""}), 0);
  const auto lines = lines_of(out);
  ASSERT_EQ(lines.size(), 1u);
  const auto at = lines[0].find("\"position_base_mm\": {\"x\": ");
  ASSERT_NE(at, std::string::npos) << lines[0];
  double x = 0, y = 0, z = 0;
  ASSERT_EQ(std::sscanf(lines[0].c_str() + at, "\"position_base_mm\": {\"x\": %lf, \"y\": %lf, \"z\": %lf", &x, &y, &z),
            3);
  // Camera (-40, 10, 300) -> base (1000 - 10, 200 - 40, 50 + 300).
  EXPECT_NEAR(x, 990, 0.05);
  EXPECT_NEAR(y, 160, 0.05);
  EXPECT_NEAR(z, 350, 0.05);
  EXPECT_NE(lines[0].find("\"sigma_base_mm\""), std::string::npos);
}
