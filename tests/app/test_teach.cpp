// sphered --teach-target: a target's geometry from rendered frames of it at
// several poses, written as a targets: entry that the config then loads and
// that matches the truth's distances. Fixed seeds; the truth only checks.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "app/teach.hpp"
#include "sphered/config_section.hpp"
#include "sphered/error.hpp"
#include "sim/renderer.hpp"
#include "support/temp_dir.hpp"
#include "sim/target_scene.hpp"
#include "targets/target_spec.hpp"

using namespace sphered;
namespace fs = std::filesystem;

namespace {

struct TempDir : test_support::TempDir {
  TempDir() : test_support::TempDir("sphered-teach") {}
};

}  // namespace

TEST(Teach, GeometryFromFramesAtSeveralPosesMatchesTheTruthAndLoads) {
  const std::vector<cv::Vec3d> geometry{{0, 0, 0}, {83, 0, 0}, {20, 62, 0}, {50, 25, 40}};
  TempDir d;
  for (int f = 0; f < 8; ++f) {
    sim::SceneSpec s;
    s.camera = sim::paper_camera();
    s.blur_sigma_px = 1.0;
    s.noise.gaussian_sigma = 2;
    s.noise.seed = static_cast<std::uint64_t>(100 + f);
    // Small moves between frames (continuity keeps the ids), a few degrees.
    const cv::Matx33d R = sim::view_rotation(10 + 2.0 * f, 15 - f, 5 + 0.5 * f);
    s.spheres = sim::place_target(geometry, R, cv::Vec3d(-40 + 2.0 * f, -20, 430), 8.0);
    char name[32];
    std::snprintf(name, sizeof name, "f%02d.png", f);
    ASSERT_TRUE(cv::imwrite((d.path / name).string(), sim::render_spheres(s).image));
  }
  Config cfg;
  cfg.calibration = sim::paper_camera();
  cfg.pipeline.radius_mm = 8;
  TeachOptions o;
  o.name = "taught";
  o.dir = d.path.string();
  o.output = (d.path / "target.yaml").string();
  ASSERT_EQ(run_teach_target(cfg, o), 0);
  std::ifstream in(o.output);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("from 8 frames"), std::string::npos) << text.str();
  ConfigSection root(YAML::Load(text.str()), "");
  const auto targets = parse_targets(root);
  ASSERT_EQ(targets.size(), 1u);
  const TargetSpec& t = targets[0];
  EXPECT_EQ(t.name, "taught");
  ASSERT_EQ(t.spheres_mm.size(), 4u);
  // The taught spheres are in the first frame's id order (left to right);
  // compare the sorted distance lists, which do not depend on the order.
  std::vector<double> taught, truth;
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t j = i + 1; j < 4; ++j) {
      taught.push_back(cv::norm(t.spheres_mm[i] - t.spheres_mm[j]));
      truth.push_back(cv::norm(geometry[i] - geometry[j]));
    }
  std::sort(taught.begin(), taught.end());
  std::sort(truth.begin(), truth.end());
  for (std::size_t k = 0; k < truth.size(); ++k) EXPECT_NEAR(taught[k], truth[k], 0.05) << "distance " << k;
  // Target coordinates: sphere 0 at the origin, sphere 1 on +x, sphere 2 in z = 0.
  EXPECT_NEAR(cv::norm(t.spheres_mm[0]), 0, 1e-3);
  EXPECT_NEAR(t.spheres_mm[1][1], 0, 1e-3);
  EXPECT_NEAR(t.spheres_mm[1][2], 0, 1e-3);
  EXPECT_NEAR(t.spheres_mm[2][2], 0, 1e-3);
  EXPECT_GT(t.geometry_sigma_mm, 0);
  EXPECT_LT(t.geometry_sigma_mm, 0.05);
}

TEST(Teach, TooFewUsableFramesIsAStartupError) {
  TempDir d;
  Config cfg;
  cfg.calibration = sim::paper_camera();
  cfg.pipeline.radius_mm = 8;
  TeachOptions o{"x", d.path.string(), ""};
  EXPECT_THROW(run_teach_target(cfg, o), StartupError);
  o.dir = (d.path / "missing").string();
  EXPECT_THROW(run_teach_target(cfg, o), StartupError);
}
