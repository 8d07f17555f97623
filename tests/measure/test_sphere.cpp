// Sphere geometry: the forward model, the three corrected centre solvers (cone,
// Vieta, tangent rays) on exact data, the uncorrected ellipse-centre error
// against the paper's closed form, and the solvers' sensitivity to edge noise.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "sphered/camera_model.hpp"
#include "measure/conic_fit.hpp"
#include "measure/sphere.hpp"
#include "measure/uncertainty.hpp"
#include "sim/renderer.hpp"

namespace sphered {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kW = 2592, kH = 1944;

// The paper's calibration without its distortion (irrelevant here: everything
// is in undistorted pixels).
CameraModel paper_camera() {
  CameraModel c = sim::paper_camera();
  c.dist = {};
  c.image_size.reset();
  return c;
}

// Sphere whose centre projects to pixel (u, v) at depth Z.
cv::Vec3d at_pixel(const CameraModel& cam, double u, double v, double Z) {
  return {(u - cam.cx) / cam.fx * Z, (v - cam.cy) / cam.fy * Z, Z};
}

// Exact silhouette points: the generators of the tangent cone, projected.
// Independent of the conic code.
std::vector<cv::Point2d> silhouette(const cv::Vec3d& X, double R, const CameraModel& cam, int n) {
  const double d = cv::norm(X);
  const cv::Vec3d ax = X / d;
  cv::Vec3d e1 = ax.cross(cv::Vec3d(0, 0, 1));
  if (cv::norm(e1) < 1e-9) e1 = cv::Vec3d(1, 0, 0);
  e1 /= cv::norm(e1);
  const cv::Vec3d e2 = ax.cross(e1);
  const double st = R / d, ct = std::sqrt(1 - st * st);
  std::vector<cv::Point2d> pts;
  for (int i = 0; i < n; ++i) {
    const double phi = 2 * kPi * (i + 0.25) / n;
    const cv::Vec3d ray = ct * ax + st * (std::cos(phi) * e1 + std::sin(phi) * e2);
    pts.push_back(project_undistorted(ray, cam));
  }
  return pts;
}

double conic_value(const Conic& c, cv::Point2d p) {
  return c.A * p.x * p.x + c.B * p.x * p.y + c.C * p.y * p.y + c.D * p.x + c.E * p.y + c.F;
}

struct Case {
  cv::Vec3d X;
  double R;
};

// On axis, on the axis lines (vertical and horizontal lines through the
// principal point), off axis, and close to all four corners; Z 250-600 mm,
// R 5-20 mm.
std::vector<Case> exact_cases(const CameraModel& cam) {
  std::vector<Case> cs;
  for (double Z : {250.0, 300.0, 450.0, 600.0})
    for (double R : {5.0, 14.0, 20.0}) {
      const double margin = cam.fx * R / Z * 1.2 + 5;  // keep the image inside the frame
      cs.push_back({{0, 0, Z}, R});                    // optical axis: the Vieta line is undefined
      cs.push_back({{1e-9, -1e-9, Z}, R});             // a hair off it
      cs.push_back({{0, 0.25 * Z, Z}, R});             // vertical line through the principal point
      cs.push_back({{-0.3 * Z, 0, Z}, R});             // horizontal
      cs.push_back({at_pixel(cam, margin, margin, Z), R});
      cs.push_back({at_pixel(cam, kW - 1 - margin, margin, Z), R});
      cs.push_back({at_pixel(cam, margin, kH - 1 - margin, Z), R});
      cs.push_back({at_pixel(cam, kW - 1 - margin, kH - 1 - margin, Z), R});
      cs.push_back({at_pixel(cam, 1900, 700, Z), R});
    }
  std::mt19937_64 rng(4242);
  std::uniform_real_distribution<double> U(0, 1);
  for (int k = 0; k < 40; ++k) {
    const double Z = 250 + 350 * U(rng), R = 5 + 15 * U(rng);
    const double margin = cam.fx * R / Z * 1.2 + 5;
    cs.push_back(
        {at_pixel(cam, margin + (kW - 1 - 2 * margin) * U(rng), margin + (kH - 1 - 2 * margin) * U(rng), Z), R});
  }
  return cs;
}

TEST(SphereGeometry, ForwardModelIsTheSilhouette) {
  const CameraModel cam = paper_camera();
  for (const Case& c : exact_cases(cam)) {
    const Conic con = sphere_image_conic(c.X, c.R, cam);
    ASSERT_TRUE(con.is_ellipse());
    const auto e = con.ellipse();
    ASSERT_TRUE(e);
    EXPECT_NEAR(con.A + con.C, 1.0, 1e-12);
    for (const cv::Point2d& p : silhouette(c.X, c.R, cam, 64)) EXPECT_LT(ellipse_distance(*e, p), 1e-8);
    // The projected centre is inside, the ellipse centre is farther from the
    // principal point along the same line.
    const cv::Point2d ob = project_undistorted(c.X, cam);
    EXPECT_LT(conic_value(con, ob), 0);
  }
}

TEST(SphereGeometry, AllCorrectedMethodsRecoverTheCentreOnExactData) {
  const CameraModel cam = paper_camera();
  double worst[3] = {0, 0, 0}, worst_agree = 0;
  int n = 0;
  for (const Case& c : exact_cases(cam)) {
    const Conic con = sphere_image_conic(c.X, c.R, cam);
    const SphereSolution cone = solve_sphere_cone(con, cam, c.R);
    const SphereSolution vieta = solve_sphere_vieta(con, cam, c.R);
    // Tangent: exact edge points, started well away from the truth.
    const auto edge = silhouette(c.X, c.R, cam, 400);
    const SphereSolution tangent = solve_sphere_tangent(edge, cam, c.R, c.X * 1.05 + cv::Vec3d(3, -2, 0));
    ASSERT_TRUE(cone.ok) << cone.reason << " X=" << c.X;
    ASSERT_TRUE(vieta.ok) << vieta.reason << " X=" << c.X;
    ASSERT_TRUE(tangent.ok) << tangent.reason << " X=" << c.X;
    const SphereSolution* sols[3] = {&cone, &vieta, &tangent};
    for (int m = 0; m < 3; ++m) {
      const double err = cv::norm(sols[m]->position_mm - c.X);
      worst[m] = std::max(worst[m], err);
      EXPECT_LT(err, 1e-6) << "method " << m << " X=" << c.X << " R=" << c.R;
      EXPECT_NEAR(sols[m]->range_mm, cv::norm(c.X), 1e-6);
      EXPECT_NEAR(sols[m]->half_angle_rad, std::asin(c.R / cv::norm(c.X)), 1e-12);
      const cv::Point2d ob = project_undistorted(c.X, cam);
      EXPECT_LT(cv::norm(sols[m]->center_px - ob), 1e-7);
    }
    // They agree with each other (the issue asks for this explicitly).
    worst_agree =
        std::max({worst_agree, cv::norm(cone.position_mm - vieta.position_mm),
                  cv::norm(cone.position_mm - tangent.position_mm), cv::norm(vieta.position_mm - tangent.position_mm)});
    ++n;
  }
  std::printf("exact data, %d spheres: max 3D error cone %.2e vieta %.2e tangent %.2e mm; max disagreement %.2e mm\n",
              n, worst[0], worst[1], worst[2], worst_agree);
  EXPECT_LT(worst_agree, 1e-6);
}

TEST(SphereGeometry, DispatchAndScaleInvariance) {
  const CameraModel cam = paper_camera();
  const cv::Vec3d X = at_pixel(cam, 2100, 1500, 320);
  const double R = 14;
  Conic con = sphere_image_conic(X, R, cam);
  const auto edge = silhouette(X, R, cam, 300);
  for (CenterMethod m : {CenterMethod::cone, CenterMethod::vieta, CenterMethod::tangent}) {
    const SphereSolution s = solve_sphere(m, con, edge, cam, R);
    ASSERT_TRUE(s.ok) << to_string(m) << ": " << s.reason;
    EXPECT_LT(cv::norm(s.position_mm - X), 1e-6) << to_string(m);
    EXPECT_EQ(center_method_from_string(to_string(m)), m);
  }
  EXPECT_EQ(center_method_from_string("ellipse_centre"), CenterMethod::ellipse_centre);
  EXPECT_FALSE(center_method_from_string("bogus"));
  // The conic's scale and sign are free.
  const Conic neg{-3 * con.A, -3 * con.B, -3 * con.C, -3 * con.D, -3 * con.E, -3 * con.F};
  for (auto* f : {&solve_sphere_cone, &solve_sphere_vieta}) {
    const SphereSolution s = f(neg, cam, R);
    ASSERT_TRUE(s.ok);
    EXPECT_LT(cv::norm(s.position_mm - X), 1e-6);
  }
  EXPECT_NEAR(sphere_distance_mm({0, 0, 300}, {30, 40, 300}), 50.0, 1e-12);
}

// |o_e o_B| = f r0^2 sqrt(X^2 + Y^2) / (Z (Z^2 - r0^2))  (docs/method.md section 1).
TEST(SphereGeometry, UncorrectedCentreIsOffByTheClosedForm) {
  CameraModel cam;
  cam.fx = cam.fy = 2303.0;
  cam.cx = 1344.87;
  cam.cy = 1010.97;
  const double r0 = 14;
  auto closed_form = [&](const cv::Vec3d& X) {
    return cam.fx * r0 * r0 * std::hypot(X[0], X[1]) / (X[2] * (X[2] * X[2] - r0 * r0));
  };
  // The paper's example: 44 mm off axis at Z = 300 -> about 0.74 px.
  const cv::Vec3d Xp(44, 0, 300);
  const Conic cp = sphere_image_conic(Xp, r0, cam);
  const SphereSolution up = solve_sphere_uncorrected(cp, cam, r0);
  ASSERT_TRUE(up.ok);
  const double off = cv::norm(up.center_px - project_undistorted(Xp, cam));
  std::printf("paper example (f 2303, r0 14, Z 300, 44 mm off axis): |o_e o_B| = %.4f px (closed form %.4f)\n", off,
              closed_form(Xp));
  EXPECT_NEAR(off, 0.7372, 5e-4);
  EXPECT_NEAR(off, closed_form(Xp), 1e-7);
  // Outward: the ellipse centre is farther from the principal point.
  EXPECT_GT(up.center_px.x, project_undistorted(Xp, cam).x);

  for (const cv::Vec3d& X : {cv::Vec3d(0, 0, 300), cv::Vec3d(-30, 55, 280), cv::Vec3d(150, 110, 300),
                             cv::Vec3d(-200, -150, 450), cv::Vec3d(10, -190, 250)}) {
    const Conic c = sphere_image_conic(X, r0, cam);
    const SphereSolution u = solve_sphere_uncorrected(c, cam, r0);
    const SphereSolution k = solve_sphere_cone(c, cam, r0);
    ASSERT_TRUE(u.ok && k.ok);
    const cv::Point2d ob = project_undistorted(X, cam);
    EXPECT_NEAR(cv::norm(u.center_px - ob), closed_form(X), 1e-7) << X;
    // Same range, wrong direction: the 3D error is the eccentricity seen from the camera.
    EXPECT_NEAR(u.range_mm, k.range_mm, 1e-9);
    EXPECT_LT(cv::norm(k.position_mm - X), 1e-6);
  }
}

// fx != fy: the offset is X r0^2 / (Z (Z^2 - r0^2)) in normalised coordinates.
TEST(SphereGeometry, UncorrectedOffsetWithAnisotropicFocalLength) {
  const CameraModel cam = paper_camera();
  const double r0 = 14;
  const cv::Vec3d X = at_pixel(cam, 2400, 1800, 300);
  const SphereSolution u = solve_sphere_uncorrected(sphere_image_conic(X, r0, cam), cam, r0);
  ASSERT_TRUE(u.ok);
  const double k = r0 * r0 / (X[2] * (X[2] * X[2] - r0 * r0));
  const cv::Point2d ob = project_undistorted(X, cam);
  EXPECT_NEAR(u.center_px.x - ob.x, cam.fx * X[0] * k, 1e-7);
  EXPECT_NEAR(u.center_px.y - ob.y, cam.fy * X[1] * k, 1e-7);
  std::printf("near the corner (2400, 1800) at Z 300: ellipse-centre offset %.3f px, 3D error %.3f mm\n",
              cv::norm(u.center_px - ob), cv::norm(u.position_mm - X));
}

TEST(SphereGeometry, BadInputFailsWithAReason) {
  const CameraModel cam = paper_camera();
  const Conic good = sphere_image_conic({10, 20, 300}, 14, cam);
  auto expect_fail = [](const SphereSolution& s, const char* what) {
    EXPECT_FALSE(s.ok) << what;
    EXPECT_FALSE(s.reason.empty()) << what;
  };
  for (auto* f : {&solve_sphere_cone, &solve_sphere_vieta, &solve_sphere_uncorrected}) {
    expect_fail(f(good, cam, 0), "zero radius");
    expect_fail(f(good, cam, -1), "negative radius");
    expect_fail(f(Conic{1, 0, -1, 0, 0, -1}, cam, 14), "hyperbola");
    expect_fail(f(Conic{1, 0, 1, 0, 0, 1}, cam, 14), "imaginary");
    expect_fail(f(Conic{std::nan(""), 0, 1, 0, 0, -1}, cam, 14), "NaN");
    CameraModel bad = cam;
    bad.fx = 0;
    expect_fail(f(good, bad, 14), "fx = 0");
  }
  const auto edge = silhouette({10, 20, 300}, 14, cam, 100);
  expect_fail(solve_sphere_tangent(std::span(edge).first(4), cam, 14, {10, 20, 300}), "4 points");
  expect_fail(solve_sphere_tangent(edge, cam, 14, {0, 0, -100}), "start behind the camera");
  expect_fail(solve_sphere_tangent(edge, cam, 0, {10, 20, 300}), "zero radius");
  expect_fail(solve_sphere(CenterMethod::tangent, Conic{1, 0, -1, 0, 0, -1}, edge, cam, 14), "no start");
}

// Sensitivity to realistic edge noise: exact silhouette points + sigma 0.02 px,
// refit with the production fit, then each method. Prints the table the
// project uses to pick the default; asserts only that every corrected method
// is within 0.05 mm at Z ~ 300.
TEST(SphereGeometry, SensitivityToEdgeNoise) {
  const CameraModel cam = paper_camera();
  const double R = 14;
  std::mt19937_64 rng(20231932);
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 0.02);
  struct Acc {
    double sum2 = 0, max = 0, sum2_px = 0;
    int n = 0;
    void add(double e, double epx) {
      sum2 += e * e;
      sum2_px += epx * epx;
      max = std::max(max, e);
      ++n;
    }
  };
  const char* names[] = {"ellipse_centre", "vieta", "cone", "tangent"};
  Acc acc[4], acc_corner[4];
  const int positions = 40, trials = 4;
  for (int p = 0; p < positions; ++p) {
    const double Z = 290 + 20 * U(rng);
    const double margin = cam.fx * R / Z * 1.2 + 5;
    // Every fourth position close to a corner (largest eccentricity).
    const bool corner = p % 4 == 0;
    double u, v;
    if (corner) {
      u = (p / 4) % 2 ? margin + 60 * U(rng) : kW - 1 - margin - 60 * U(rng);
      v = (p / 8) % 2 ? margin + 60 * U(rng) : kH - 1 - margin - 60 * U(rng);
    } else {
      u = margin + (kW - 1 - 2 * margin) * U(rng);
      v = margin + (kH - 1 - 2 * margin) * U(rng);
    }
    const cv::Vec3d X = at_pixel(cam, u, v, Z);
    const cv::Point2d ob = project_undistorted(X, cam);
    const int n_edge = static_cast<int>(2 * kPi * cam.fx * R / Z);  // ~1 point per edge pixel
    const auto exact = silhouette(X, R, cam, n_edge);
    for (int t = 0; t < trials; ++t) {
      std::vector<cv::Point2d> pts = exact;
      for (auto& q : pts) q += cv::Point2d{N(rng), N(rng)};
      const EllipseFit fit = fit_ellipse_robust(pts);
      ASSERT_TRUE(fit.ok) << fit.reason;
      SphereSolution s[4] = {solve_sphere_uncorrected(fit.conic, cam, R), solve_sphere_vieta(fit.conic, cam, R),
                             solve_sphere_cone(fit.conic, cam, R), SphereSolution{}};
      s[3] = solve_sphere_tangent(pts, cam, R, s[2].position_mm);
      for (int m = 0; m < 4; ++m) {
        ASSERT_TRUE(s[m].ok) << names[m] << ": " << s[m].reason;
        const double e = cv::norm(s[m].position_mm - X), epx = cv::norm(s[m].center_px - ob);
        acc[m].add(e, epx);
        if (corner) acc_corner[m].add(e, epx);
      }
    }
  }
  std::printf("\nedge noise sigma 0.02 px, R 14 mm, Z 290-310 mm, %d positions x %d trials (paper camera)\n", positions,
              trials);
  std::printf("%-15s %12s %12s %14s %12s %14s\n", "method", "rms 3D mm", "max 3D mm", "rms centre px", "corner rms",
              "corner max mm");
  for (int m = 0; m < 4; ++m)
    std::printf("%-15s %12.5f %12.5f %14.5f %12.5f %14.5f\n", names[m], std::sqrt(acc[m].sum2 / acc[m].n), acc[m].max,
                std::sqrt(acc[m].sum2_px / acc[m].n), std::sqrt(acc_corner[m].sum2 / acc_corner[m].n),
                acc_corner[m].max);
  for (int m = 1; m < 4; ++m) EXPECT_LT(acc[m].max, 0.05) << names[m];
  // Without the correction the corner spheres are off by far more than noise.
  EXPECT_GT(acc_corner[0].max, 0.1);
}

// A partial arc (a third of the rim hidden) with edge noise: the range is
// poorly held there and the Gauss-Newton step stalls at the rounding floor
// (1e-11 of |X|); the tangent fit must still report convergence, from every
// start, with the same answer (its convergence test once flipped between -O1
// and -O2 builds, and the pipeline then solved the sphere another way).
TEST(SphereGeometry, TangentFitConvergesOnAPartialArcAtTheRoundingFloor) {
  const CameraModel cam = paper_camera();
  const double R = 14;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> N(0.0, 0.03);
  for (int k = 0; k < 40; ++k) {
    const cv::Vec3d X = at_pixel(cam, 200 + 55 * k, 150 + 40 * k, 500 + 3 * k);
    std::vector<cv::Point2d> arc;
    const std::vector<cv::Point2d> rim = silhouette(X, R, cam, 900);
    for (std::size_t i = 0; i < rim.size(); ++i)
      if ((i + 25 * static_cast<std::size_t>(k)) % 900 < 590) arc.push_back(rim[i] + cv::Point2d{N(rng), N(rng)});
    const SphereSolution a = solve_sphere_tangent(arc, cam, R, X + cv::Vec3d(0.5, -0.4, 3));
    const SphereSolution b = solve_sphere_tangent(arc, cam, R, X + cv::Vec3d(-0.3, 0.2, -2));
    ASSERT_TRUE(a.ok) << k << ": " << a.reason;
    ASSERT_TRUE(b.ok) << k << ": " << b.reason;
    EXPECT_LT(cv::norm(a.position_mm - b.position_mm), 1e-6) << k;
    EXPECT_LT(cv::norm(a.position_mm - X), 0.2) << k;
  }
}

// The free arc's model check (measure/uncertainty.hpp): no growth while the
// two estimates agree within their combined sigma, growth continuous in chi2,
// and nearly the whole difference once they disagree grossly.
TEST(SphereGeometry, ModelAgreementWidensTheSigmaContinuously) {
  const CameraModel cam = paper_camera();
  SphereSigma p, c;
  p.ok = c.ok = true;
  p.cov_mm = cv::Matx33d::eye() * (0.01 * 0.01);
  c.cov_mm = cv::Matx33d::eye() * (0.03 * 0.03);
  const cv::Vec3d X(10, -20, 500);
  const double s = std::sqrt(0.01 * 0.01 + 0.03 * 0.03);  // combined sigma per axis
  double last = 0;
  for (double z : {0.5, 1.0, 1.7, 1.8, 2.0, 3.0, 10.0, 40.0}) {
    const ModelAgreement a = check_model_agreement(X, p, X + cv::Vec3d(0, 0, z * s), c, cam);
    ASSERT_TRUE(a.ok);
    EXPECT_NEAR(a.chi2, z * z, 1e-9);
    const double sz = a.widened.sigma_mm[2];
    EXPECT_NEAR(a.widened.sigma_mm[0], 0.01, 1e-12);  // only along the difference
    if (z * z <= kModelAgreementChi2) {
      EXPECT_NEAR(sz, 0.01, 1e-12) << z;
    } else {
      EXPECT_GT(sz, last) << z;
      EXPECT_LT(sz, std::hypot(0.01, z * s) + 1e-12) << z;
    }
    last = sz;
  }
  // Gross disagreement: the sigma covers the difference itself.
  const ModelAgreement g = check_model_agreement(X, p, X + cv::Vec3d(0, 0, 40 * s), c, cam);
  EXPECT_GT(g.widened.sigma_mm[2], 0.95 * 40 * s);
  SphereSigma bad;
  EXPECT_FALSE(check_model_agreement(X, bad, X, c, cam).ok);
}

// Two covariances of one sphere with different shapes (the tangent rays' and
// the partial rim ellipse's): the cover is at least each in every direction,
// no more than their sum, and the larger one itself when it already holds the
// other.
TEST(SphereGeometry, CoverSigmaHoldsBothCovariancesInEveryDirection) {
  const CameraModel cam = paper_camera();
  const cv::Vec3d X(-210, 26, 493);
  const auto make = [&](const cv::Matx33d& C) {
    SphereSigma g;
    g.ok = true;
    g.cov_mm = C;
    return g;
  };
  // Long along the line of sight, thin across it, in two different tilts.
  const cv::Matx33d A(0.006, 0.0, -0.01, 0.0, 0.0001, 0.0, -0.01, 0.0, 0.04);
  const cv::Matx33d B(0.007, 0.001, 0.012, 0.001, 0.0016, 0.002, 0.012, 0.002, 0.043);
  const SphereSigma c = cover_sigma(make(A), make(B), X, cam);
  ASSERT_TRUE(c.ok);
  std::mt19937 rng(5);
  std::normal_distribution<double> N(0, 1);
  for (int k = 0; k < 2000; ++k) {
    cv::Vec3d v(N(rng), N(rng), N(rng));
    v /= cv::norm(v);
    const double vc = (v.t() * c.cov_mm * v)(0), va = (v.t() * A * v)(0), vb = (v.t() * B * v)(0);
    EXPECT_GE(vc, va * (1 - 1e-9)) << k;
    EXPECT_GE(vc, vb * (1 - 1e-9)) << k;
    EXPECT_LE(vc, (va + vb) * (1 + 1e-9)) << k;
  }
  // The larger trace (B's) alone is short of A in some direction: that was
  // the old rule's gap. The cover keeps B's y sigma (A's thin axis).
  double worst = 1;
  for (int k = 0; k < 2000; ++k) {
    cv::Vec3d v(N(rng), N(rng), N(rng));
    v /= cv::norm(v);
    worst = std::min(worst, (v.t() * B * v)(0) / (v.t() * A * v)(0));
  }
  EXPECT_GT(cv::trace(B), cv::trace(A));
  EXPECT_LT(worst, 0.8);
  EXPECT_GE(c.sigma_mm[1], 0.04 - 1e-12);
  EXPECT_LT(c.sigma_mm[1], 0.041);
  EXPECT_NEAR(c.sigma_3d_mm, std::sqrt(cv::trace(c.cov_mm)), 1e-12);
  // A covariance that already holds the other is returned as it is.
  const SphereSigma same = cover_sigma(make(B * 4.0), make(B), X, cam);
  ASSERT_TRUE(same.ok);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR(same.cov_mm(i, j), 4.0 * B(i, j), 1e-12);
  // One side missing: the other.
  SphereSigma bad;
  EXPECT_NEAR(cover_sigma(bad, make(A), X, cam).cov_mm(2, 2), 0.04, 1e-15);
}

}  // namespace
}  // namespace sphered
