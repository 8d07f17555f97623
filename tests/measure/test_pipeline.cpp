#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"
#include "support/frames.hpp"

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

using test_support::frame_of;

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

// The tracked path carries state between frames (ROI, contour, edge width,
// shaded decision): over a moving sequence with fresh noise per frame it must
// stay as accurate as the cold path is on each frame.
TEST(Pipeline, TrackedSequenceOfMovingSpheresStaysOnTruth) {
  for (sim::Look look : {sim::Look::bright, sim::Look::lambert}) {
    Pipeline tracked(sim::paper_camera(), params());
    PipelineParams cold_p = params();
    cold_p.tracking = false;
    Pipeline cold(sim::paper_camera(), cold_p);
    double worst_tracked = 0, worst_cold = 0, worst_step = 0;
    for (int k = 0; k < 12; ++k) {
      sim::SceneSpec s = three_spheres(100 + static_cast<std::uint64_t>(k));
      s.look = look;
      s.spheres.resize(2);
      for (auto& sp : s.spheres) sp.center_mm += cv::Vec3d(1.5 * k, -0.8 * k, 0.5 * k);
      const auto r = sim::render_spheres(s);
      const Measurement mt = tracked.measure(frame_of(r.image, static_cast<std::uint64_t>(k)));
      const Measurement mc = cold.measure(frame_of(r.image, static_cast<std::uint64_t>(k)));
      ASSERT_EQ(mt.spheres.size(), 2u) << sim::to_string(look) << " frame " << k;
      ASSERT_EQ(mc.spheres.size(), 2u);
      for (std::size_t i = 0; i < 2; ++i) {
        ASSERT_TRUE(mt.spheres[i].valid) << mt.spheres[i].reason;
        const cv::Vec3d truth = r.truth[0].projected_center_px.x < r.truth[1].projected_center_px.x
                                    ? r.truth[i].center_mm
                                    : r.truth[1 - i].center_mm;
        worst_tracked = std::max(worst_tracked, cv::norm(mt.spheres[i].position_mm - truth));
        worst_cold = std::max(worst_cold, cv::norm(mc.spheres[i].position_mm - truth));
      }
      ASSERT_EQ(mt.distances.size(), 1u);
      worst_step = std::max(worst_step,
                            std::abs(mt.distances[0].d_mm - cv::norm(s.spheres[0].center_mm - s.spheres[1].center_mm)));
    }
    const double limit = look == sim::Look::bright ? 0.05 : 0.1;
    EXPECT_LT(worst_tracked, limit) << sim::to_string(look);
    EXPECT_LT(worst_tracked, 1.5 * worst_cold + 0.005) << sim::to_string(look) << ": tracking must not cost accuracy";
    EXPECT_LT(worst_step, look == sim::Look::bright ? 0.008 : 0.02) << sim::to_string(look);
  }
}

// A defocused, noisy, flat sphere tracked from frame to frame: its tracked
// frames skip the profile, and the edge operator's width estimate collapses
// on most of them (blur 3.9 px, noise 5: 2-4 mm off at 7-13 sigma, valid,
// before the last profile's width stood in for the profile: Blob::profile_var).
// Every frame measured within its sigma.
TEST(Pipeline, TrackedDefocusedNoisySpheresStayWithinTheirSigma) {
  Pipeline p(sim::paper_camera(), params());
  double sq = 0, worst = 0;
  int n = 0, valid = 0, frames = 0;
  for (int k = 0; k < 16; ++k) {
    sim::SceneSpec s = three_spheres(300 + static_cast<std::uint64_t>(k));
    s.spheres = {{{-60, -20, 330}, 14}, {{0, 40, 320}, 14}, {{70, -10, 310}, 14}};
    s.foreground = 151;
    s.blur_sigma_px = 3.9;
    s.noise.gaussian_sigma = 5;
    const auto r = sim::render_spheres(s);
    const Measurement m = p.measure(frame_of(r.image, static_cast<std::uint64_t>(k)));
    ASSERT_EQ(m.spheres.size(), 3u) << "frame " << k;
    ++frames;
    for (const SphereResult& sp : m.spheres) {
      if (!sp.valid) continue;
      ++valid;
      const auto& t = *std::min_element(r.truth.begin(), r.truth.end(), [&](const auto& a, const auto& b) {
        return cv::norm(a.center_mm - sp.position_mm) < cv::norm(b.center_mm - sp.position_mm);
      });
      for (int a = 0; a < 3; ++a) {
        const double z = (sp.position_mm[a] - t.center_mm[a]) / sp.sigma_mm[a];
        sq += z * z;
        worst = std::max(worst, std::abs(z));
        ++n;
      }
    }
  }
  ASSERT_GT(n, 0);
  std::printf("tracked, blur 3.9, noise 5: %d of %d valid, |error|/sigma RMS %.2f, max %.1f\n", valid, 3 * frames,
              std::sqrt(sq / n), worst);
  EXPECT_GE(valid, 2 * frames);
  EXPECT_LE(std::sqrt(sq / n), 1.5);
  EXPECT_LE(worst, 5.0);
}

// The look (shaded or not) is carried while tracking but decided again by the
// periodic full search: lighting that changes mid-run is followed.
TEST(Pipeline, ChangeOfLookIsFollowedAfterTheNextFullSearch) {
  PipelineParams p = params();
  p.redetect_every = 4;
  Pipeline pipe(sim::paper_camera(), p);
  double last_error = 1e9;
  for (int k = 0; k < 10; ++k) {
    sim::SceneSpec s = three_spheres(200 + static_cast<std::uint64_t>(k));
    s.spheres.resize(1);
    s.look = k < 3 ? sim::Look::bright : sim::Look::lambert;
    const auto r = sim::render_spheres(s);
    const Measurement m = pipe.measure(frame_of(r.image, static_cast<std::uint64_t>(k)));
    ASSERT_EQ(m.spheres.size(), 1u) << "frame " << k;
    ASSERT_TRUE(m.spheres[0].valid) << m.spheres[0].reason;
    last_error = cv::norm(m.spheres[0].position_mm - r.truth[0].center_mm);
  }
  // Measured as flat, a shaded sphere reads ~0.3 px small: ~0.8 mm of range.
  EXPECT_LT(last_error, 0.05);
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

// Flat: the speck must not make the sphere look shaded (it once did: 0.56 mm).
// Shaded: the profile fit pools every pixel near the limb, speck included.
TEST(Pipeline, DustSpeckOnTheEdgeDoesNotMoveTheSphere) {
  for (sim::Look look : {sim::Look::bright, sim::Look::lambert}) {
    sim::SceneSpec s = three_spheres(6);
    s.spheres.resize(1);
    s.look = look;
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
    EXPECT_LT(cv::norm(a.spheres[0].position_mm - b.spheres[0].position_mm), 0.01) << sim::to_string(look);
    EXPECT_LT(b.spheres[0].edge_points, a.spheres[0].edge_points) << "speck points are rejected";
  }
}

// The shortest edges.profile_reach_px the configuration takes; the pipeline
// itself also copes with less (std::clamp with lo > hi once lurked there).
TEST(Pipeline, ShortConfiguredProfileReachStillMeasures) {
  sim::SceneSpec s = three_spheres(12);
  s.look = sim::Look::lambert;
  const auto r = sim::render_spheres(s);
  PipelineParams p = params();
  p.profile_reach_px = 4;
  Pipeline pipe(s.camera, p);
  const Measurement m = pipe.measure(frame_of(r.image));
  ASSERT_EQ(m.spheres.size(), 3u);
  for (const auto& sp : m.spheres) {
    ASSERT_TRUE(sp.valid) << sp.reason;
    double best = 1e9;
    for (const auto& t : r.truth) best = std::min(best, cv::norm(sp.position_mm - t.center_mm));
    EXPECT_LT(best, 0.06) << "a short reach is noisier (0.004-0.034 mm here), not wrong";
  }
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
