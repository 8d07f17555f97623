#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "capture/sim/sim_source.hpp"
#include "capture/frame_source_factory.hpp"
#include "sphered/error.hpp"

using namespace sphered;
using sphered::capture::SimSource;

namespace {

CameraConfig small_scene(double fps = 200) {
  CameraConfig c;
  c.backend = Backend::sim;
  c.fps = fps;
  sim::SceneSpec& s = c.sim.scene;
  s.camera.fx = s.camera.fy = 400;
  s.camera.cx = 159.5;
  s.camera.cy = 119.5;
  s.camera.image_size = cv::Size(320, 240);
  s.size = cv::Size(320, 240);
  s.supersample = 4;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = 11;
  s.spheres.push_back({cv::Vec3d(-20, 0, 300), 10});
  s.spheres.push_back({cv::Vec3d(25, 10, 320), 10});
  return c;
}

std::vector<Frame> grab(SimSource& src, int n) {
  std::vector<Frame> out;
  while (static_cast<int>(out.size()) < n) {
    auto f = src.next(std::chrono::milliseconds(500));
    if (f) out.push_back(std::move(*f));
  }
  return out;
}

}  // namespace

TEST(SimSource, SameConfigGivesTheSameFrames) {
  SimSource a(small_scene()), b(small_scene());
  a.start();
  b.start();
  const auto fa = grab(a, 3), fb = grab(b, 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(fa[i].meta.sequence, static_cast<std::uint64_t>(i));
    EXPECT_EQ(fa[i].meta.status, FrameStatus::ok);
    ASSERT_EQ(fa[i].image.size(), cv::Size(320, 240));
    ASSERT_EQ(fa[i].image.type(), CV_8UC1);
    EXPECT_EQ(cv::norm(fa[i].image, fb[i].image, cv::NORM_INF), 0) << "frame " << i;
  }
  // Static scene, but each frame has its own noise.
  EXPECT_GT(cv::norm(fa[0].image, fa[1].image, cv::NORM_L1), 0);
  EXPECT_LT(fa[0].meta.t_monotonic_ns, fa[1].meta.t_monotonic_ns);
  EXPECT_GT(fa[0].meta.t_realtime_ns, 1'600'000'000'000'000'000);
}

TEST(SimSource, LinearMotionBouncesWithinTravel) {
  CameraConfig c = small_scene();
  c.sim.motion.kind = MotionKind::linear;
  c.sim.motion.velocity_mm_s = {10, 0, 0};
  EXPECT_NEAR(capture::sim_centres_at(c.sim, 1.0)[0][0], -20 + 10, 1e-12);  // unbounded
  c.sim.motion.travel_mm = 5;
  EXPECT_NEAR(capture::sim_centres_at(c.sim, 0.3)[0][0], -20 + 3, 1e-12);
  EXPECT_NEAR(capture::sim_centres_at(c.sim, 0.5)[0][0], -20 + 5, 1e-12);  // turning point
  EXPECT_NEAR(capture::sim_centres_at(c.sim, 0.7)[0][0], -20 + 3, 1e-12);  // on the way back
  EXPECT_NEAR(capture::sim_centres_at(c.sim, 1.5)[0][0], -20 - 5, 1e-12);  // other end
  EXPECT_NEAR(capture::sim_centres_at(c.sim, 2.0)[0][0], -20, 1e-12);      // full period
  EXPECT_EQ(capture::sim_centres_at(c.sim, 0.3)[1][1], 10);                // y, z untouched
}

TEST(SimSource, CircularMotionStartsAtTheConfiguredCentre) {
  CameraConfig c = small_scene();
  c.sim.motion.kind = MotionKind::circular;
  c.sim.motion.radius_mm = 4;
  c.sim.motion.period_s = 2;
  const auto at = [&](double t) { return capture::sim_centres_at(c.sim, t)[0]; };
  EXPECT_LT(cv::norm(at(0) - cv::Vec3d(-20, 0, 300)), 1e-12);
  EXPECT_LT(cv::norm(at(0.5) - cv::Vec3d(-24, 4, 300)), 1e-12);
  EXPECT_LT(cv::norm(at(1.0) - cv::Vec3d(-28, 0, 300)), 1e-12);
  EXPECT_LT(cv::norm(at(2.0) - cv::Vec3d(-20, 0, 300)), 1e-9);
}

TEST(SimSource, FramesFollowTheMotionAndTruthIsKept) {
  CameraConfig c = small_scene(100);
  c.sim.motion.kind = MotionKind::linear;
  c.sim.motion.velocity_mm_s = {100, 0, 0};  // 1 mm per frame at 100 fps
  const auto truth_path =
      std::filesystem::temp_directory_path() / ("sphered_truth_" + std::to_string(getpid()) + ".jsonl");
  c.sim.truth_jsonl = truth_path.string();
  {
    SimSource src(c);
    src.start();
    const auto frames = grab(src, 4);
    for (const auto& f : frames) {
      const auto truth = src.truth_for(f.meta.sequence);
      ASSERT_TRUE(truth.has_value());
      ASSERT_EQ(truth->size(), 2u);
      EXPECT_NEAR((*truth)[0].center_mm[0], -20 + static_cast<double>(f.meta.sequence), 1e-9);
      EXPECT_EQ((*truth)[0].center_mm, src.scene_for(f.meta.sequence).spheres[0].center_mm);
      EXPECT_TRUE((*truth)[0].fully_visible);
    }
    // The moving sphere changes the picture beyond noise: the first and last
    // frames differ strongly around the sphere's left limb.
    const cv::Rect limb(100, 100, 40, 40);
    EXPECT_GT(cv::norm(frames[0].image(limb), frames[3].image(limb), cv::NORM_L1), 40 * 255.0);
    EXPECT_FALSE(src.truth_for(1000).has_value());
    src.stop();
  }
  std::ifstream in(truth_path);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    EXPECT_NE(line.find("\"seq\":" + std::to_string(n) + ","), std::string::npos) << line;
    EXPECT_NE(line.find("\"center_mm\":["), std::string::npos) << line;
    ++n;
  }
  EXPECT_EQ(n, 4);
  std::filesystem::remove(truth_path);
}

TEST(SimSource, NextWaitsForTheFramePeriod) {
  SimSource src(small_scene(2));  // 500 ms period
  src.start();
  ASSERT_TRUE(src.next(std::chrono::milliseconds(1000)).has_value());  // first frame is due at once
  EXPECT_FALSE(src.next(std::chrono::milliseconds(5)).has_value());    // the next one is not
  EXPECT_EQ(src.stats().timeouts, 1u);
  EXPECT_EQ(src.stats().frames, 1u);
}

TEST(SimSource, SphereWithoutRadiusIsAStartupError) {
  CameraConfig c = small_scene();
  c.sim.scene.spheres[0].radius_mm = 0;
  EXPECT_THROW(SimSource{c}, StartupError);
  resolve_sim_radius(c, 14);
  EXPECT_NO_THROW(SimSource{c});
}

TEST(SimSource, RegistryBuildsTheSimBackend) {
  const auto src = make_frame_source(small_scene());
  EXPECT_NE(src->describe().find("sim 320x240"), std::string::npos) << src->describe();
}
