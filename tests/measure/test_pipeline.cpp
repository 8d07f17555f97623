#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "sphered/measure/pipeline.hpp"
#include "sphered/sim/renderer.hpp"

using namespace sphered;

namespace {

sim::SceneSpec three_spheres(std::uint64_t seed) {
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.size = {2592, 1944};
  s.spheres = {{{60, 20, 300}, 14}, {{-80, -30, 310}, 14}, {{0, 45, 290}, 14}};
  s.blur_sigma_px = 1.2;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = seed;
  return s;
}

Frame frame_of(const cv::Mat& img, std::uint64_t seq = 0) {
  Frame f;
  f.image = img;
  f.meta.sequence = seq;
  return f;
}

PipelineParams params() {
  PipelineParams p;
  p.radius_mm = 14;
  return p;
}

}  // namespace

TEST(Pipeline, MeasuresThreeSpheresWithIdsLeftToRight) {
  const auto scene = three_spheres(3);
  const auto r = sim::render_spheres(scene);
  Pipeline pipe(scene.camera, params());
  const Measurement m = pipe.measure(frame_of(r.image));
  ASSERT_EQ(m.status, MeasureStatus::ok) << m.error;
  ASSERT_EQ(m.spheres.size(), 3u);
  std::vector<cv::Vec3d> truth(3);
  for (std::size_t i = 0; i < 3; ++i) {
    const SphereResult& s = m.spheres[i];
    EXPECT_EQ(s.id, static_cast<int>(i));
    EXPECT_TRUE(s.valid) << s.reason;
    if (i) {
      EXPECT_LT(m.spheres[i - 1].center_px.x, s.center_px.x);
    }
    const sim::SphereTruth* t = nullptr;
    for (const auto& tr : r.truth)
      if (cv::norm(tr.projected_center_px - s.center_px) < 2) t = &tr;
    ASSERT_NE(t, nullptr);
    truth[i] = t->center_mm;
    EXPECT_LT(cv::norm(s.position_mm - t->center_mm), 0.05) << s.position_mm << " vs " << t->center_mm;
    EXPECT_LT(cv::norm(s.center_px - t->projected_center_px), 0.02);
    EXPECT_GT(s.edge_points, 300);
    EXPECT_LT(s.fit_rms_px, 0.1);
  }
  ASSERT_EQ(m.distances.size(), 3u);
  for (const auto& d : m.distances) {
    EXPECT_LT(d.a, d.b);
    EXPECT_NEAR(d.d_mm, cv::norm(m.spheres[d.a].position_mm - m.spheres[d.b].position_mm), 1e-9);
    EXPECT_NEAR(d.d_mm, cv::norm(truth[d.a] - truth[d.b]), 0.02);
  }
}

TEST(Pipeline, SteadyStateTrackingGivesTheSameAnswerAsCold) {
  const auto scene = three_spheres(4);
  const auto r = sim::render_spheres(scene);
  PipelineParams cold_p = params();
  cold_p.tracking = false;
  Pipeline cold(scene.camera, cold_p), tracked(scene.camera, params());
  const Measurement a = cold.measure(frame_of(r.image));
  tracked.measure(frame_of(r.image));
  const Measurement b = tracked.measure(frame_of(r.image, 1));
  ASSERT_EQ(a.spheres.size(), b.spheres.size());
  for (std::size_t i = 0; i < a.spheres.size(); ++i)
    EXPECT_LT(cv::norm(a.spheres[i].position_mm - b.spheres[i].position_mm), 1e-3);
}

TEST(Pipeline, SphereCutByTheBorderIsReportedInvalid) {
  sim::SceneSpec s = three_spheres(5);
  const cv::Point2d xn = s.camera.undistort_to_normalized({20, 900});
  s.spheres.push_back({{xn.x * 300, xn.y * 300, 300}, 14});
  const auto r = sim::render_spheres(s);
  Pipeline pipe(s.camera, params());
  const Measurement m = pipe.measure(frame_of(r.image));
  ASSERT_EQ(m.spheres.size(), 4u);
  EXPECT_FALSE(m.spheres[0].valid);
  EXPECT_NE(m.spheres[0].reason.find("border"), std::string::npos);
  EXPECT_EQ(m.spheres[0].id, 0);
  EXPECT_EQ(m.distances.size(), 3u) << "distances only between valid spheres";
}

TEST(Pipeline, BadFramesAreErrorsNotExceptions) {
  CameraModel cam = sim::paper_camera();
  Pipeline pipe(cam, params());
  Measurement m = pipe.measure(frame_of(cv::Mat(100, 120, CV_8UC1, cv::Scalar(0))));
  EXPECT_EQ(m.status, MeasureStatus::error);
  EXPECT_NE(m.error.find("wrong frame size 120x100"), std::string::npos) << m.error;
  m = pipe.measure(frame_of(cv::Mat()));
  EXPECT_EQ(m.status, MeasureStatus::error);
  Frame corrupt = frame_of(cv::Mat(1944, 2592, CV_8UC1, cv::Scalar(0)));
  corrupt.meta.status = FrameStatus::incomplete;
  m = pipe.measure(corrupt);
  EXPECT_EQ(m.status, MeasureStatus::error);
  m = pipe.measure(frame_of(cv::Mat(1944, 2592, CV_8UC1, cv::Scalar(40))));
  EXPECT_EQ(m.status, MeasureStatus::no_sphere);
  EXPECT_TRUE(m.spheres.empty());
}

TEST(Pipeline, DustSpeckOnTheEdgeDoesNotMoveTheSphere) {
  sim::SceneSpec s = three_spheres(6);
  s.spheres.resize(1);
  const auto clean = sim::render_spheres(s);
  cv::Mat dusty = clean.image.clone();
  const auto& t = clean.truth[0];
  // A dark speck sitting on the silhouette's right-hand edge.
  const cv::Point2d edge(t.bbox.x + t.bbox.width - 1, t.bbox.y + t.bbox.height / 2.0);
  cv::circle(dusty, cv::Point(cvRound(edge.x) - 1, cvRound(edge.y)), 3, cv::Scalar(20), cv::FILLED, cv::LINE_AA);
  Pipeline pa(s.camera, params()), pb(s.camera, params());
  const Measurement a = pa.measure(frame_of(clean.image));
  const Measurement b = pb.measure(frame_of(dusty));
  ASSERT_EQ(a.spheres.size(), 1u);
  ASSERT_EQ(b.spheres.size(), 1u);
  ASSERT_TRUE(b.spheres[0].valid) << b.spheres[0].reason;
  EXPECT_LT(cv::norm(a.spheres[0].position_mm - b.spheres[0].position_mm), 0.01);
  EXPECT_LT(b.spheres[0].edge_points, a.spheres[0].edge_points) << "speck points are rejected";
}

TEST(Pipeline, BacklitAndShadedSpheresAreMeasured) {
  for (sim::Look look : {sim::Look::backlit, sim::Look::lambert}) {
    sim::SceneSpec s = three_spheres(7);
    s.look = look;  // backlit: the renderer swaps the levels (dark sphere, bright background)
    const auto r = sim::render_spheres(s);
    Pipeline pipe(s.camera, params());
    const Measurement m = pipe.measure(frame_of(r.image));
    ASSERT_EQ(m.spheres.size(), 3u) << sim::to_string(look);
    for (const auto& sp : m.spheres) EXPECT_TRUE(sp.valid) << sim::to_string(look) << ": " << sp.reason;
  }
}

TEST(Pipeline, NonSphericalBlobIsRejectedWithReason) {
  // A flat ellipse (a tilted disc, not a sphere) in the middle of the frame.
  cv::Mat img(1944, 2592, CV_8UC1, cv::Scalar(20));
  cv::ellipse(img, cv::Point(1300, 1000), cv::Size(140, 70), 30, 0, 360, cv::Scalar(200), cv::FILLED, cv::LINE_AA);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
  Pipeline pipe(sim::paper_camera(), params());
  const Measurement m = pipe.measure(frame_of(img));
  ASSERT_EQ(m.spheres.size(), 1u);
  EXPECT_FALSE(m.spheres[0].valid);
  EXPECT_NE(m.spheres[0].reason.find("not sphere-shaped"), std::string::npos) << m.spheres[0].reason;
  EXPECT_TRUE(m.distances.empty());
}
