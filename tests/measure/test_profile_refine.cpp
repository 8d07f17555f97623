#include <gtest/gtest.h>

#include <array>
#include <stdexcept>

#include "measure/profile_refine.hpp"
#include "sim/renderer.hpp"

using namespace sphered;

namespace {

struct Scene {
  sim::RenderedFrame frame;
  sim::SphereTruth truth;
  CameraModel camera;
};

Scene one_sphere(sim::Look look, double z_mm, std::uint64_t seed, double noise = 2) {
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.size = {2592, 1944};
  s.spheres = {{{10, -5, z_mm}, 14}};
  s.look = look;
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = noise;
  s.noise.seed = seed;
  Scene out{sim::render_spheres(s), {}, s.camera};
  out.truth = out.frame.truth[0];
  return out;
}

// The ellipse a step-model edge operator reports for a shaded sphere: the
// true silhouette shrunk by a few tenths of a pixel (the refinement's input).
Ellipse shrunk(const Ellipse& e, double by_px) {
  Ellipse out = e;
  out.a -= by_px;
  out.b -= by_px;
  return out;
}

cv::Rect region_of(const Scene& s) {
  const cv::Rect bb = s.truth.bbox;
  return cv::Rect(bb.x - 20, bb.y - 20, bb.width + 40, bb.height + 40) &
         cv::Rect(0, 0, s.frame.image.cols, s.frame.image.rows);
}

}  // namespace

TEST(ProfileRefine, ShadedSphereIsDetectedAndItsSizeRecovered) {
  const Scene s = one_sphere(sim::Look::lambert, 400, 3);
  const UndistortTable table(s.camera, s.frame.image.size());
  const Ellipse given = shrunk(s.truth.ellipse_undistorted, 0.3);
  const ProfileFit f = fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), given, table, 12.0, 12.0);
  ASSERT_TRUE(f.ok);
  EXPECT_TRUE(f.shaded()) << "ramp " << f.ramp << " step " << f.step;
  const Ellipse fixed = apply_profile_shift(given, f);
  EXPECT_NEAR(fixed.a, s.truth.ellipse_undistorted.a, 0.02);
  EXPECT_NEAR(fixed.b, s.truth.ellipse_undistorted.b, 0.02);
  EXPECT_NEAR(f.sigma_px, 1.04, 0.1) << "blur 1 px plus the pixel's own area";
}

TEST(ProfileRefine, FlatSphereIsNotShadedAndLeftAlone) {
  const Scene s = one_sphere(sim::Look::bright, 400, 4);
  const UndistortTable table(s.camera, s.frame.image.size());
  const Ellipse given = s.truth.ellipse_undistorted;
  const ProfileFit f = fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), given, table, 6.0, 6.0);
  ASSERT_TRUE(f.ok);
  EXPECT_FALSE(f.shaded()) << "ramp " << f.ramp << " step " << f.step;
  EXPECT_NEAR(f.shift_px, 0.0, 0.03);
  const Ellipse same = apply_profile_shift(given, f);
  EXPECT_EQ(same.a, given.a);
  EXPECT_EQ(same.b, given.b);
}

// Any reach works (bins of 0.1 px need not divide it) and the region variant,
// which skips blocks far from the ring, sees exactly the pixels a band holding
// every region pixel gives.
TEST(ProfileRefine, RegionFitSkipsOnlyPixelsOutOfReachForAnyReach) {
  const Scene s = one_sphere(sim::Look::lambert, 600, 5);
  const UndistortTable table(s.camera, s.frame.image.size());
  const Ellipse given = shrunk(s.truth.ellipse_undistorted, 0.3);
  const cv::Rect region = region_of(s);
  std::vector<cv::Point> all;
  for (int y = region.y; y < region.y + region.height; ++y)
    for (int x = region.x; x < region.x + region.width; ++x) all.emplace_back(x, y);
  for (double reach : {4.5, 7.33, 10.07, 12.0}) {
    const ProfileFit a = fit_silhouette_profile(s.frame.image, {0, 0}, region, given, table, reach, reach);
    ASSERT_TRUE(a.ok) << reach;
    // The band variant has a fixed 4.5 px reach: compare there exactly, elsewhere
    // check the fit stays on the silhouette.
    if (reach == 4.5) {
      const ProfileFit b = fit_silhouette_profile(s.frame.image, {0, 0}, all, given, table);
      EXPECT_EQ(a.samples, b.samples);  // the same pixels
      // ... summarised with another trim (the band's bins are interquartile).
      EXPECT_NEAR(a.shift_px, b.shift_px, 0.01);
    }
    const Ellipse fixed = apply_profile_shift(given, a);
    EXPECT_NEAR(0.5 * (fixed.a + fixed.b), 0.5 * (s.truth.ellipse_undistorted.a + s.truth.ellipse_undistorted.b), 0.03)
        << "reach " << reach;
  }
}

// Deep into the sphere the limb ramp bends away from sqrt(u): the model's
// four-term series must follow it. Noise-free, so only model error (and 8-bit
// rounding, ~0.002 px) is left; the old two-term model was 0.005 / 0.015 px
// small at 0.4 / 0.6 rho here.
TEST(ProfileRefine, DeepReachIntoTheLimbStaysUnbiased) {
  for (double z : {250.0, 600.0}) {
    const Scene s = one_sphere(sim::Look::lambert, z, 8, 0.0);
    const UndistortTable table(s.camera, s.frame.image.size());
    const Ellipse& truth = s.truth.ellipse_undistorted;
    const Ellipse given = shrunk(truth, 0.3);
    const double rho = 0.5 * (truth.a + truth.b);
    for (double depth : {0.2, 0.4, 0.6}) {
      const ProfileFit f = fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), given, table, depth * rho, 12.0);
      ASSERT_TRUE(f.ok) << z << " " << depth;
      const Ellipse fixed = apply_profile_shift(given, f);
      EXPECT_NEAR(0.5 * (fixed.a + fixed.b), rho, 0.004) << "Z " << z << " mm, reach " << depth << " rho";
    }
  }
}

// Inside and outside reach are separate: the outside one only drops pixels.
TEST(ProfileRefine, OutsideReachOnlyLimitsTheBackgroundSide) {
  const Scene s = one_sphere(sim::Look::lambert, 600, 9);
  const UndistortTable table(s.camera, s.frame.image.size());
  const Ellipse given = shrunk(s.truth.ellipse_undistorted, 0.3);
  const double rho = 0.5 * (s.truth.ellipse_undistorted.a + s.truth.ellipse_undistorted.b);
  const ProfileFit wide = fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), given, table, 20.0, 20.0);
  const ProfileFit narrow = fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), given, table, 20.0, 5.0);
  ASSERT_TRUE(wide.ok);
  ASSERT_TRUE(narrow.ok);
  // The ring 5..20 px outside the given ellipse (radius rho - 0.3) is all that
  // is gone: pi ((rho + 19.7)^2 - (rho + 4.7)^2) pixels.
  const double ring = 2 * M_PI * (rho - 0.3 + 12.5) * 15;
  EXPECT_NEAR(wide.samples - narrow.samples, ring, 0.03 * ring);
  for (const ProfileFit* f : {&wide, &narrow})
    EXPECT_NEAR(0.5 * (apply_profile_shift(given, *f).a + apply_profile_shift(given, *f).b), rho, 0.015);
}

// The region pass takes undistorted positions a table cell's row at a time.
TEST(ProfileRefine, TableRowsInACellMatchThePointLookup) {
  const CameraModel cam = sim::paper_camera();
  const UndistortTable table(cam, {2592, 1944});
  double worst = 0;
  std::array<cv::Point2d, 8> row;
  for (int y : {0, 5, 803, 1943})
    for (int x0 : {0, 3, 1296, 2584, 2591}) {
      const int n = std::min(8 - x0 % 8, 2592 - x0);
      table.row_in_cell(x0, y, n, row.data());
      for (int k = 0; k < n; ++k) {
        const cv::Point2d p = table(x0 + k, y);
        worst = std::max(worst, cv::norm(row[static_cast<std::size_t>(k)] - p));
      }
    }
  EXPECT_LT(worst, 1e-9);
  // And the table is what the camera model says (its documented 2e-3 px).
  for (const cv::Point2d p : {cv::Point2d(7, 9), cv::Point2d(1300, 1000), cv::Point2d(2590, 1940)})
    EXPECT_LT(cv::norm(table(p.x, p.y) - cam.undistort_pixel(p)), 2e-3) << p;
  EXPECT_THROW(UndistortTable(cam, {2592, 1944}, 0), std::invalid_argument);
  EXPECT_THROW(UndistortTable(cam, {2592, 1944}, 65), std::invalid_argument);
}

TEST(ProfileRefine, DegenerateInputIsNotOk) {
  const Scene s = one_sphere(sim::Look::lambert, 400, 6);
  const UndistortTable table(s.camera, s.frame.image.size());
  Ellipse bad = s.truth.ellipse_undistorted;
  bad.a = 0;
  EXPECT_FALSE(fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), bad, table, 6.0, 6.0).ok);
  // Nowhere near the sphere: too few filled bins.
  Ellipse elsewhere = s.truth.ellipse_undistorted;
  elsewhere.cx += 600;
  EXPECT_FALSE(fit_silhouette_profile(s.frame.image, {0, 0}, region_of(s), elsewhere, table, 6.0, 6.0).shaded());
}

// The look decision cannot make the size jump: between the significance
// thresholds the share of the limb correction grows continuously with the
// test statistic, so a sphere whose limb_z the noise moves by a little moves
// by a little.
TEST(ProfileRefine, LookWeightBlendsContinuouslyBetweenTheThresholds) {
  ProfileFit f;
  f.ok = true;
  f.shift_px = 0.3;
  f.sigma_px = 1.0;
  const Ellipse e{100, 100, 50, 50, 0};
  double last_w = 0, last_a = e.a;
  for (double w = 0; w <= 1.0 + 1e-12; w += 0.01) {
    const Ellipse g = apply_profile_shift(e, f, w);
    EXPECT_LE(g.a - last_a, 0.31 * 0.011) << "step " << w;
    EXPECT_GE(g.a, last_a);
    last_a = g.a;
    last_w = w;
  }
  EXPECT_NEAR(last_a - e.a, 0.3 + 1.0 / 100, 1e-9) << "all of it at weight 1";
  EXPECT_EQ(apply_profile_shift(e, f, 0.0).a, e.a) << "none of it at weight 0";
  EXPECT_EQ(ProfileFit::kLimbZFlat < ProfileFit::kLimbZShaded, true);
  (void)last_w;
}
