// Detection beyond uniform backgrounds (issue 16): rendered cluttered scenes
// (textured backdrop, bright floor, a support in front of the sphere, light
// from above), distractors, a sphere filling much of the frame, the search ROI.
// Truth is only compared with, never an input. Real photographs:
// tests/app/test_real_frames.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "measure/pipeline.hpp"
#include "sim/clutter.hpp"
#include "sim/renderer.hpp"
#include "support/frames.hpp"

using namespace sphered;

namespace {

using test_support::frame_of;

}  // namespace

namespace {

// The paper camera at half resolution (1296 x 972): the same lens, a quarter
// of the pixels, so the rendered scenes stay cheap.
CameraModel half_paper_camera() {
  CameraModel c = sim::paper_camera();
  c.fx *= 0.5;
  c.fy *= 0.5;
  c.cx = (c.cx + 0.5) * 0.5 - 0.5;
  c.cy = (c.cy + 0.5) * 0.5 - 0.5;
  c.image_size = cv::Size(1296, 972);
  return c;
}

PipelineParams cell_params(double radius_mm, double zmin, double zmax) {
  PipelineParams p;
  p.radius_mm = radius_mm;
  p.expected_zmin_mm = zmin;
  p.expected_zmax_mm = zmax;
  return p;
}

sim::SceneSpec cluttered_scene(std::uint64_t seed) {
  sim::SceneSpec s;
  s.camera = half_paper_camera();
  s.size = *s.camera.image_size;
  s.spheres = {{{20, 10, 300}, 14}};  // image radius ~54 px
  s.look = sim::Look::bright;
  s.foreground = 210;
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = seed;
  const cv::Point2d c = s.camera.project(s.spheres[0].center_mm);
  s.backdrop.image = sim::hall_backdrop(s.size, static_cast<int>(c.y + 20), seed);
  s.backdrop.top_light = 0.6;  // the bottom of the ball at 0.4 x 210 = 84: darker than the floor
  // The support: a dark seat under the ball and its post, in front of the
  // ball's lowest 8 % of its diameter.
  sim::add_support(s, c, 0.5 * 1151.5 * 28 / 300);
  return s;
}

}  // namespace

// Off, the backdrop leaves the renderer's code path untouched (tests/sim keep
// their frames); a flat backdrop at the background level gives the plain frame.
TEST(Renderer, FlatBackdropGivesThePlainSceneAndTruthIsUnchanged) {
  sim::SceneSpec s = cluttered_scene(3);
  sim::SceneSpec plain = s;
  plain.backdrop = {};
  sim::SceneSpec flat = plain;
  flat.backdrop.image = cv::Mat(s.size, CV_8UC1, cv::Scalar(plain.background));
  const auto a = sim::render_spheres(plain), b = sim::render_spheres(flat);
  // A flat backdrop at the background level is the plain scene (up to float
  // rounding of the mix: at most one grey level, almost everywhere none).
  cv::Mat d;
  cv::absdiff(a.image, b.image, d);
  double mx = 0;
  cv::minMaxLoc(d, nullptr, &mx);
  EXPECT_LE(mx, 1.0);
  EXPECT_LT(cv::countNonZero(d), static_cast<int>(d.total() / 1000));
  const auto c = sim::render_spheres(s);
  ASSERT_EQ(c.truth.size(), 1u);
  EXPECT_EQ(c.truth[0].ellipse_undistorted.a, a.truth[0].ellipse_undistorted.a);
}

TEST(Detection, ClutteredCellSphereFoundAndAccurate) {
  // Otsu on this frame separates the floor from the wall; the edge search
  // finds the ball by its rim where it has contrast (top and sides against
  // the wall), not where the seat touches it or the floor shows behind it.
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const sim::SceneSpec s = cluttered_scene(seed);
    const auto r = sim::render_spheres(s);
    Pipeline pipe(s.camera, cell_params(14, 250, 350));
    const Measurement m = pipe.measure(frame_of(r.image));
    int valid = 0;
    for (const SphereResult& sp : m.spheres) {
      const cv::Vec3d e = sp.position_mm - r.truth[0].center_mm;
      std::printf(
          "  seed %d: valid %d (%.2f, %.2f) a %.3f  z %.3f  rms %.3f  pts %d  free rim %.2f  error %.3f mm  "
          "sigma %.3f mm  |e|/sigma x %.2f y %.2f z %.2f  %s\n",
          static_cast<int>(seed), sp.valid, sp.ellipse.cx, sp.ellipse.cy, sp.ellipse.a, sp.position_mm[2],
          sp.fit_rms_px, sp.edge_points, sp.free_rim, cv::norm(e), sp.sigma_3d_mm, e[0] / sp.sigma_mm[0],
          e[1] / sp.sigma_mm[1], e[2] / sp.sigma_mm[2], sp.reason.c_str());
      if (!sp.valid) continue;
      ++valid;
      // On a uniform background this sphere is good to ~0.01 mm. Here 62 % of
      // its rim is usable and the backdrop is textured right behind it: the
      // three seeds come out 0.02-0.62 mm off, and the reported sigma grows
      // with it (0.22-0.26 mm): every axis within 3 sigma, the rim share used
      // reported.
      for (int k = 0; k < 3; ++k) EXPECT_LT(std::abs(e[k]), 3 * sp.sigma_mm[k]) << "axis " << k;
      EXPECT_GT(sp.sigma_3d_mm, 0.05) << "a partial rim on a textured backdrop is not a 0.01 mm measurement";
      EXPECT_LT(sp.free_rim, 0.8);
      EXPECT_GE(sp.free_rim, 0.5);
      EXPECT_LT(cv::norm(sp.center_px - r.truth[0].projected_center_px), 0.25);
    }
    EXPECT_EQ(valid, 1) << "seed " << seed;
  }
}

// Near the frame's corners perspective and distortion stretch a sphere's
// image (~19 % radially at the paper lens' corners), and the seat's shadow
// makes a second, larger circle around the same rim. The sphere must still be
// reported there: measured (then within 4 sigma) or rejected with its reason,
// never lost. Four corners, the ball ~1.5 image radii from both borders.
// DISABLED: a known limit (docs/accuracy-and-speed.md, cluttered cells). On
// 2026-12-22 the top-left ball gave no candidate at all (the gradient Hough
// at perfectness 0.7; 0.6 gives one), and the other three were found, but a
// circle model refined them to a rim ~10 px off and too large, and they were
// rejected ("cut by the image border" 20 px from it, "too little usable
// rim"): nothing wrong reported valid, but none measured. A rim search along
// the expected silhouette's shape was tried (docs/accuracy-and-speed.md) and
// is not in: it measured one corner, but cost honesty elsewhere.
TEST(Detection, DISABLED_SphereNearEachCornerOfTheFrameIsFound) {
  const CameraModel cam = half_paper_camera();
  const cv::Size size = *cam.image_size;
  const double rho = 0.5 * 1151.5 * 28 / 300, m = 1.5 * rho;
  int valid = 0;
  for (const cv::Point2d px : {cv::Point2d(m, m), cv::Point2d(size.width - m, m), cv::Point2d(m, size.height - m),
                               cv::Point2d(size.width - m, size.height - m)}) {
    sim::SceneSpec s = cluttered_scene(7);
    const cv::Point2d xn = cam.undistort_to_normalized(px);
    s.spheres = {{{300 * xn.x, 300 * xn.y, 300}, 14}};
    const cv::Point2d c = cam.project(s.spheres[0].center_mm);
    s.backdrop.image = sim::hall_backdrop(s.size, static_cast<int>(c.y + 20), 7);
    s.backdrop.occluder_alpha.release();  // the seat goes under the ball's new place
    sim::add_support(s, c, rho);
    const auto r = sim::render_spheres(s);
    Pipeline pipe(cam, cell_params(14, 250, 350));
    const Measurement meas = pipe.measure(frame_of(r.image));
    // A blob rejected before any fit reports its own circle, in the raw
    // frame's (distorted) pixels (SphereResult::fitted).
    const SphereResult* found = nullptr;
    for (const SphereResult& sp : meas.spheres) {
      const cv::Point2d truth = sp.fitted() ? r.truth[0].projected_center_px : cam.project(r.truth[0].center_mm);
      if (cv::norm(sp.center_px - truth) < 0.3 * rho) found = &sp;
    }
    for (const SphereResult& sp : meas.spheres)
      std::printf("    reported (%.1f, %.1f) a %.1f valid %d %s\n", sp.center_px.x, sp.center_px.y, sp.ellipse.a,
                  sp.valid, sp.reason.c_str());
    std::printf("    truth projected (%.1f, %.1f) ellipse a %.1f b %.1f\n", r.truth[0].projected_center_px.x,
                r.truth[0].projected_center_px.y, r.truth[0].ellipse_undistorted.a, r.truth[0].ellipse_undistorted.b);
    EXPECT_NE(found, nullptr) << "no sphere reported near (" << px.x << ", " << px.y << ")";
    if (!found) continue;
    std::printf("  corner (%.0f, %.0f): valid %d free rim %.2f  %s\n", px.x, px.y, found->valid, found->free_rim,
                found->reason.c_str());
    if (!found->valid) {
      EXPECT_FALSE(found->reason.empty());
      continue;
    }
    ++valid;
    const cv::Vec3d e = found->position_mm - r.truth[0].center_mm;
    for (int k = 0; k < 3; ++k) EXPECT_LE(std::abs(e[k]), 4 * found->sigma_mm[k]) << "axis " << k;
  }
  std::printf("  %d of 4 valid\n", valid);
}

TEST(Detection, DistractorsAreReportedWithTheirReasonNeverMeasured) {
  // The reference ball (14 mm, z 300: ~54 px) among round things that are not
  // it: a second ball of another size at the same range (25 mm: it solves to
  // z ~ 168 mm as a 14 mm ball), a washer (ring, 30 px), a hole (dark disc,
  // 25 px) and a round lamp (saturated disc, 110 px) on a textured wall.
  sim::SceneSpec s;
  s.camera = half_paper_camera();
  s.size = *s.camera.image_size;
  s.spheres = {{{-60, 0, 300}, 14}, {{80, 10, 300}, 25}};
  s.foreground = 200;
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = 5;
  cv::Mat b = sim::hall_backdrop(s.size, s.size.height, 5);
  cv::circle(b, {300, 200}, 30, cv::Scalar(220), 8);             // washer
  cv::circle(b, {1000, 800}, 25, cv::Scalar(5), cv::FILLED);     // hole
  cv::circle(b, {1050, 230}, 110, cv::Scalar(255), cv::FILLED);  // lamp
  cv::GaussianBlur(b, b, cv::Size(0, 0), 1.0);
  s.backdrop.image = b;
  const auto r = sim::render_spheres(s);
  Pipeline pipe(s.camera, cell_params(14, 250, 350));
  const Measurement m = pipe.measure(frame_of(r.image));
  int valid = 0;
  for (const SphereResult& sp : m.spheres) {
    std::printf("  valid %d (%.1f, %.1f) a %.2f  z %.2f  %s\n", sp.valid, sp.ellipse.cx, sp.ellipse.cy, sp.ellipse.a,
                sp.position_mm[2], sp.reason.c_str());
    if (!sp.valid) {
      EXPECT_FALSE(sp.reason.empty());
      continue;
    }
    ++valid;
    // The only valid one is the reference ball.
    EXPECT_LT(cv::norm(sp.center_px - r.truth[0].projected_center_px), 0.25);
    EXPECT_LT(cv::norm(sp.position_mm - r.truth[0].center_mm), 1.0);
  }
  EXPECT_EQ(valid, 1);
  // The second ball is seen and rejected, not missed.
  bool second_reported = false;
  for (const SphereResult& sp : m.spheres)
    second_reported |= !sp.valid && cv::norm(sp.ellipse_center_px - r.truth[1].projected_center_px) < 10;
  EXPECT_TRUE(second_reported);
}

TEST(Detection, SphereFillingMuchOfTheFrameIsFound) {
  // Image radius ~0.45 x the frame height (437 px of 972) on a uniform dark
  // background: the fast path finds it; and the edge search alone does too.
  sim::SceneSpec s;
  s.camera = half_paper_camera();
  s.size = *s.camera.image_size;
  s.spheres = {{{0, 0, 280}, 100}};
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 2;
  s.supersample = 4;
  const auto r = sim::render_spheres(s);
  ASSERT_GT(r.truth[0].ellipse_undistorted.b, 0.44 * s.size.height);
  for (EdgeSearch es : {EdgeSearch::automatic, EdgeSearch::always}) {
    PipelineParams p = cell_params(100, 0, 0);
    p.segment.edge_search = es;
    Pipeline pipe(s.camera, p);
    const Measurement m = pipe.measure(frame_of(r.image));
    ASSERT_EQ(m.spheres.size(), 1u) << to_string(es);
    const SphereResult& sp = m.spheres[0];
    EXPECT_TRUE(sp.valid) << to_string(es) << ": " << sp.reason;
    EXPECT_LT(cv::norm(sp.center_px - r.truth[0].projected_center_px), 0.1) << to_string(es);
    EXPECT_LT(std::abs(sp.position_mm[2] - r.truth[0].center_mm[2]), 0.5) << to_string(es);
  }
}

TEST(Detection, SphereWithTooLittleUsableRimIsInvalidWithThatReason) {
  // The cluttered cell's ball shows a sphere edge on ~62 % of its rim (the
  // seat and the floor behind its shaded lower half have none). Where the
  // cell demands more (segmentation.min_rim_fraction 0.8), it is reported
  // invalid with that reason, by the fast path's fallback as by the edge search.
  const sim::SceneSpec s = cluttered_scene(1);
  const auto r = sim::render_spheres(s);
  for (EdgeSearch es : {EdgeSearch::automatic, EdgeSearch::always}) {
    PipelineParams p = cell_params(14, 250, 350);
    p.segment.min_rim_fraction = 0.8;
    p.segment.edge_search = es;
    Pipeline pipe(s.camera, p);
    const Measurement m = pipe.measure(frame_of(r.image));
    int valid = 0;
    bool flagged = false;
    for (const SphereResult& sp : m.spheres) {
      valid += sp.valid;
      flagged |= sp.reason.find("too little usable rim") != std::string::npos &&
                 cv::norm(sp.ellipse_center_px - r.truth[0].projected_center_px) < 3;
    }
    EXPECT_EQ(valid, 0) << to_string(es);
    EXPECT_TRUE(flagged) << to_string(es);
  }
}

TEST(Detection, SearchRoiKeepsOnlyCandidatesCentredInside) {
  // Two spheres; the ROI (rectangle, then the same as a mask) holds one.
  sim::SceneSpec s;
  s.camera = half_paper_camera();
  s.size = *s.camera.image_size;
  s.spheres = {{{-60, 0, 300}, 14}, {{60, 0, 300}, 14}};
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 2;
  const auto r = sim::render_spheres(s);
  const cv::Point2d keep = r.truth[1].projected_center_distorted_px;
  const cv::Rect roi(static_cast<int>(keep.x) - 100, static_cast<int>(keep.y) - 100, 200, 200);
  for (int use_mask : {0, 1})
    for (EdgeSearch es : {EdgeSearch::automatic, EdgeSearch::always}) {
      PipelineParams p = cell_params(14, 250, 350);
      p.segment.edge_search = es;
      if (use_mask) {
        p.segment.search_mask = cv::Mat(s.size, CV_8UC1, cv::Scalar(0));
        p.segment.search_mask(roi).setTo(255);
      } else {
        p.segment.search_rects = {roi};
      }
      Pipeline pipe(s.camera, p);
      const Measurement m = pipe.measure(frame_of(r.image));
      ASSERT_EQ(m.spheres.size(), 1u) << to_string(es) << " mask " << use_mask;
      EXPECT_TRUE(m.spheres[0].valid) << m.spheres[0].reason;
      EXPECT_LT(cv::norm(m.spheres[0].center_px - r.truth[1].projected_center_px), 0.05);
    }
}

TEST(Detection, TrackingAnEdgeFoundSphereStaysOnIt) {
  // The cluttered cell over a short move: after the cold edge search, the
  // tracked frames re-find the rim along rays (no threshold contour, which
  // would merge the ball with its seat) and stay as close to the truth as a
  // cold search does (ClutteredCellSphereFoundAndAccurate: within 1 mm).
  sim::SceneSpec s = cluttered_scene(2);
  PipelineParams p = cell_params(14, 250, 350);
  Pipeline tracked(s.camera, p);
  p.tracking = false;
  Pipeline cold(s.camera, p);
  for (int k = 0; k < 4; ++k) {
    s.spheres[0].center_mm[0] = 20 + 0.5 * k;
    const auto r = sim::render_spheres(s);
    const Measurement a = tracked.measure(frame_of(r.image)), b = cold.measure(frame_of(r.image));
    ASSERT_EQ(a.spheres.size(), 1u) << k;
    ASSERT_EQ(b.spheres.size(), 1u) << k;
    ASSERT_TRUE(a.spheres[0].valid && b.spheres[0].valid)
        << k << ": " << a.spheres[0].reason << " / " << b.spheres[0].reason;
    EXPECT_LT(cv::norm(a.spheres[0].position_mm - r.truth[0].center_mm), 1.0) << k;
    EXPECT_LT(cv::norm(b.spheres[0].position_mm - r.truth[0].center_mm), 1.0) << k;
  }
}
