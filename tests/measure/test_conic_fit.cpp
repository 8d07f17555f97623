// Ellipse fitting: conic helpers, exact orthogonal distance, the direct fit and
// the robust fit with geometric refinement. Exact data must come back to
// rounding; noisy data must be unbiased; outliers must not move the centre.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "measure/conic_fit.hpp"

namespace sphered {
namespace {

constexpr double kPi = std::numbers::pi;

cv::Point2d on_ellipse(const Ellipse& e, double phi) {
  const double th = e.angle_deg * kPi / 180.0;
  const double u = e.a * std::cos(phi), v = e.b * std::sin(phi);
  return {e.cx + u * std::cos(th) - v * std::sin(th), e.cy + u * std::sin(th) + v * std::cos(th)};
}

// Unit outward normal at parameter phi.
cv::Point2d normal_at(const Ellipse& e, double phi) {
  const double th = e.angle_deg * kPi / 180.0;
  double gx = std::cos(phi) / e.a, gy = std::sin(phi) / e.b;
  const double n = std::hypot(gx, gy);
  gx /= n;
  gy /= n;
  return {gx * std::cos(th) - gy * std::sin(th), gx * std::sin(th) + gy * std::cos(th)};
}

std::vector<cv::Point2d> sample(const Ellipse& e, int n, double phi0 = 0, double arc = 2 * kPi) {
  std::vector<cv::Point2d> pts;
  const bool full = arc >= 2 * kPi;
  for (int i = 0; i < n; ++i) {
    const double t = full ? i / static_cast<double>(n) : i / static_cast<double>(n - 1);
    pts.push_back(on_ellipse(e, phi0 + arc * t));
  }
  return pts;
}

// Angle difference modulo 180 degrees.
double angle_diff_deg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 180.0);
  return std::min(d, 180.0 - d);
}

void expect_same_ellipse(const Ellipse& got, const Ellipse& want, double rel, const char* what) {
  const double tol = rel * want.a;
  EXPECT_NEAR(got.cx, want.cx, tol) << what;
  EXPECT_NEAR(got.cy, want.cy, tol) << what;
  EXPECT_NEAR(got.a, want.a, tol) << what;
  EXPECT_NEAR(got.b, want.b, tol) << what;
  // The angle is only defined as well as the eccentricity allows.
  if (want.a - want.b > 1e-3 * want.a) {
    EXPECT_LT(angle_diff_deg(got.angle_deg, want.angle_deg) * kPi / 180.0, rel * want.a / (want.a - want.b) * 10)
        << what;
  }
}

// ---------------------------------------------------------------------------
// Conic helpers

TEST(Conic, EllipseRoundTripAndAngleConvention) {
  const double angles[] = {0, 1, 30, 45, 89.5, 90, 91, 135, 179.9};
  for (double ang : angles) {
    for (double ratio : {1.0, 0.999, 0.7, 0.2}) {
      const Ellipse e{1234.5, 876.25, 50.0, 50.0 * ratio, ang};
      const Conic c = conic_from_ellipse(e);
      ASSERT_TRUE(c.is_ellipse());
      const auto back = c.ellipse();
      ASSERT_TRUE(back);
      EXPECT_GE(back->a, back->b);
      EXPECT_GE(back->angle_deg, 0.0);
      EXPECT_LT(back->angle_deg, 180.0);
      // Conic coefficients of an ellipse far from the origin carry (|c|/a)^2
      // rounding: ~1e-12 here.
      expect_same_ellipse(*back, e, 1e-10, "round trip");
      // Every sampled point satisfies the conic and lies on the curve.
      for (const auto& p : sample(e, 16)) {
        const double val = c.A * p.x * p.x + c.B * p.x * p.y + c.C * p.y * p.y + c.D * p.x + c.E * p.y + c.F;
        EXPECT_NEAR(val, 0.0, 1e-9);
      }
      const cv::Point2d ctr = c.center();
      EXPECT_NEAR(ctr.x, e.cx, 1e-9);
      EXPECT_NEAR(ctr.y, e.cy, 1e-9);
    }
  }
  // Angle from +x towards +y (y down): the a-axis of a 30 degree ellipse points
  // to (cos 30, sin 30), i.e. right and *down* in the image.
  const Ellipse e{0, 0, 10, 5, 30};
  const Conic c = conic_from_ellipse(e);
  const cv::Point2d tip{10 * std::cos(kPi / 6), 10 * std::sin(kPi / 6)};
  EXPECT_NEAR(c.A * tip.x * tip.x + c.B * tip.x * tip.y + c.C * tip.y * tip.y + c.F, 0.0, 1e-12);
  // A conic scaled by -1 is the same ellipse.
  const Conic neg{-c.A, -c.B, -c.C, -c.D, -c.E, -c.F};
  ASSERT_TRUE(neg.ellipse());
  EXPECT_NEAR(neg.ellipse()->angle_deg, 30.0, 1e-12);
}

TEST(Conic, MatrixAndTransform) {
  const Ellipse e{300.5, -20.25, 40, 25, 70};
  const Conic c = conic_from_ellipse(e);
  const Conic m = Conic::from_matrix(c.matrix());
  EXPECT_DOUBLE_EQ(m.A, c.A);
  EXPECT_DOUBLE_EQ(m.B, c.B);
  EXPECT_DOUBLE_EQ(m.F, c.F);
  const cv::Matx33d M = c.matrix();
  EXPECT_DOUBLE_EQ(M(0, 1), M(1, 0));
  // transformed(t, s): the same curve in x' = s (x - t).
  const cv::Point2d t{290, -10};
  const double s = 0.125;
  const Conic ct = c.transformed(t, s);
  const auto et = ct.ellipse();
  ASSERT_TRUE(et);
  EXPECT_NEAR(et->cx, s * (e.cx - t.x), 1e-12);
  EXPECT_NEAR(et->cy, s * (e.cy - t.y), 1e-12);
  EXPECT_NEAR(et->a, s * e.a, 1e-12);
  EXPECT_NEAR(et->b, s * e.b, 1e-12);
  EXPECT_NEAR(et->angle_deg, e.angle_deg, 1e-10);
}

TEST(Conic, NonEllipsesGiveNullopt) {
  EXPECT_FALSE((Conic{1, 0, -1, 0, 0, -1}).ellipse());  // hyperbola
  EXPECT_FALSE((Conic{1, 0, 0, 0, -1, 0}).ellipse());   // parabola
  EXPECT_FALSE((Conic{1, 0, 1, 0, 0, 1}).ellipse());    // imaginary ellipse
  EXPECT_FALSE((Conic{1, 0, 1, 0, 0, 0}).ellipse());    // a single point
  EXPECT_FALSE((Conic{std::nan(""), 0, 1, 0, 0, -1}).ellipse());
}

// ---------------------------------------------------------------------------
// Orthogonal distance against brute force

double brute_distance(const Ellipse& e, cv::Point2d p) {
  // Dense sampling, then golden-section refinement around the best sample.
  const int n = 4000;
  auto dist = [&](double phi) { return cv::norm(on_ellipse(e, phi) - p); };
  int best = 0;
  double bd = 1e300;
  for (int i = 0; i < n; ++i) {
    const double d = dist(2 * kPi * i / n);
    if (d < bd) {
      bd = d;
      best = i;
    }
  }
  double lo = 2 * kPi * (best - 1) / n, hi = 2 * kPi * (best + 1) / n;
  const double g = (std::sqrt(5.0) - 1) / 2;
  for (int it = 0; it < 90; ++it) {
    const double m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    if (dist(m1) < dist(m2))
      hi = m2;
    else
      lo = m1;
  }
  return std::min(bd, dist((lo + hi) / 2));
}

TEST(EllipseDistance, MatchesBruteForce) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  const Ellipse shapes[] = {{100, 200, 80, 80, 0},                // circle
                            {100, 200, 80, 80 * (1 - 1e-9), 17},  // near-circle (our usual case)
                            {100, 200, 80, 79, 33},
                            {-5, 7, 50, 10, 120},  // eccentric: interior points near the evolute
                            {0, 0, 5, 3, 90},      // small
                            {1500, 1000, 500, 420, 179}};
  for (const Ellipse& e : shapes) {
    for (int k = 0; k < 200; ++k) {
      // Points anywhere from the centre out to twice the size, plus points very
      // close to the curve on both sides.
      cv::Point2d p;
      if (k % 3 == 0) {
        const double phi = 2 * kPi * U(rng);
        const cv::Point2d n = normal_at(e, phi);
        p = on_ellipse(e, phi) + n * ((U(rng) - 0.5) * 0.2);
      } else {
        const double r = 2 * e.a * U(rng), ang = 2 * kPi * U(rng);
        p = {e.cx + r * std::cos(ang), e.cy + r * std::sin(ang)};
      }
      const double got = ellipse_distance(e, p);
      const double want = brute_distance(e, p);
      ASSERT_NEAR(got, want, 1e-9 * std::max(1.0, e.a)) << "ellipse a=" << e.a << " b=" << e.b << " p=" << p;
    }
    // Special points: the centre, points on both axes, inside and outside.
    const double th = e.angle_deg * kPi / 180.0;
    const cv::Point2d ax{std::cos(th), std::sin(th)}, bx{-std::sin(th), std::cos(th)};
    const cv::Point2d c{e.cx, e.cy};
    for (double s : {0.0, 0.1, 0.5, 0.99, 1.0, 1.01, 2.0}) {
      for (const cv::Point2d& p : {c + ax * (s * e.a), c - ax * (s * e.a), c + bx * (s * e.b), c - bx * (s * e.b)}) {
        EXPECT_NEAR(ellipse_distance(e, p), brute_distance(e, p), 1e-9 * std::max(1.0, e.a)) << "axis point " << p;
      }
    }
  }
  // Points exactly on the curve are at distance ~0.
  const Ellipse e{10, 20, 30, 12, 40};
  for (const auto& p : sample(e, 50)) EXPECT_LT(ellipse_distance(e, p), 1e-12);
  // Garbage in: NaN, never a crash.
  EXPECT_TRUE(std::isnan(ellipse_distance(e, {std::nan(""), 0})));
  EXPECT_TRUE(std::isnan(ellipse_distance(Ellipse{0, 0, -1, 1, 0}, {1, 1})));
  // b = 0: the segment.
  EXPECT_NEAR(ellipse_distance(Ellipse{0, 0, 2, 0, 0}, {3, 4}), std::hypot(1.0, 4.0), 1e-12);
}

// ---------------------------------------------------------------------------
// Exact data: the direct and the robust fit recover the ellipse to rounding.

TEST(FitConic, ExactPointsRecoverParameters) {
  struct Case {
    Ellipse e;
    double arc_deg;
    int n;
  };
  std::vector<Case> cases;
  for (double a : {5.0, 20.0, 107.0, 500.0})
    for (double ratio : {1.0, 0.98, 0.6, 0.3})
      for (double ang : {0.0, 37.0, 90.0, 151.0})
        for (double arc : {360.0, 180.0, 90.0}) {
          // Centres spread over a 2592 x 1944 frame: conditioning of pixel coordinates.
          const Ellipse e{150 + 17 * a, 1800 - 3 * a, a, a * ratio, ang};
          cases.push_back({e, arc, a < 10 ? 40 : static_cast<int>(std::min(3000.0, 6 * a))});
        }
  int checked = 0;
  for (const Case& cs : cases) {
    const auto pts = sample(cs.e, cs.n, 0.3, cs.arc_deg * kPi / 180.0);
    const auto direct = fit_conic_direct(pts);
    ASSERT_TRUE(direct) << "a=" << cs.e.a;
    ASSERT_TRUE(direct->ellipse());
    expect_same_ellipse(*direct->ellipse(), cs.e, 1e-9, "direct");

    FitParams prm;
    prm.min_points = 6;
    const EllipseFit fit = fit_ellipse_robust(pts, prm);
    ASSERT_TRUE(fit.ok) << fit.reason;
    EXPECT_EQ(fit.inliers, cs.n);
    EXPECT_LT(fit.rms_px, 1e-9 * cs.e.a);
    expect_same_ellipse(fit.ellipse, cs.e, 1e-9, "robust");
    expect_same_ellipse(*fit.conic.ellipse(), cs.e, 1e-9, "robust conic");
    ++checked;
  }
  EXPECT_EQ(checked, 192);
}

TEST(FitConic, WeightsSelectPoints) {
  // Zero weights remove points: half the points are from another ellipse.
  const Ellipse e1{400, 300, 60, 55, 20}, e2{420, 310, 80, 40, 100};
  auto pts = sample(e1, 200);
  const auto other = sample(e2, 200);
  std::vector<double> w(400, 1.0);
  for (int i = 0; i < 200; ++i) {
    pts.push_back(other[static_cast<std::size_t>(i)]);
    w[static_cast<std::size_t>(200 + i)] = 0.0;
  }
  const auto c = fit_conic_direct(pts, w);
  ASSERT_TRUE(c);
  expect_same_ellipse(*c->ellipse(), e1, 1e-9, "weighted");
  // Mismatched weight count is rejected.
  EXPECT_FALSE(fit_conic_direct(pts, std::vector<double>(3, 1.0)));
}

// ---------------------------------------------------------------------------
// Noise: unbiased centres; the geometric refinement removes the algebraic bias.

struct Stats {
  double sum = 0, sum2 = 0;
  int n = 0;
  void add(double v) {
    sum += v;
    sum2 += v * v;
    ++n;
  }
  double mean() const { return sum / n; }
  double sd() const { return std::sqrt(std::max(0.0, sum2 / n - mean() * mean())); }
  double se() const { return sd() / std::sqrt(static_cast<double>(n)); }
};

TEST(FitEllipseRobust, NoisyCentresAreUnbiased) {
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> N(0, 0.05);
  std::uniform_real_distribution<double> U(0, 1);
  Stats ex, ey, ea;
  for (int trial = 0; trial < 300; ++trial) {
    const double a = 40 + 120 * U(rng);
    const Ellipse e{300 + 2000 * U(rng), 200 + 1500 * U(rng), a, a * (0.97 + 0.03 * U(rng)), 180 * U(rng)};
    auto pts = sample(e, static_cast<int>(2 * kPi * a), 2 * kPi * U(rng));
    for (auto& p : pts) p += cv::Point2d{N(rng), N(rng)};
    const EllipseFit fit = fit_ellipse_robust(pts);
    ASSERT_TRUE(fit.ok) << fit.reason;
    ex.add(fit.ellipse.cx - e.cx);
    ey.add(fit.ellipse.cy - e.cy);
    ea.add(fit.ellipse.a - e.a);
    // No good point may be rejected at this noise level in a meaningful number.
    EXPECT_GT(fit.inliers, static_cast<int>(0.99 * pts.size()));
    EXPECT_NEAR(fit.rms_px, 0.05, 0.01);
  }
  std::printf("noisy centres (sigma 0.05 px, 300 ellipses): mean err x %.5f y %.5f px (se %.5f), sd %.5f px\n",
              ex.mean(), ey.mean(), ex.se(), ex.sd());
  EXPECT_LT(std::abs(ex.mean()), 4 * ex.se() + 1e-4);
  EXPECT_LT(std::abs(ey.mean()), 4 * ey.se() + 1e-4);
  EXPECT_LT(ex.sd(), 0.01);
  EXPECT_LT(ey.sd(), 0.01);
}

// The residual's shape part (EllipseFit::structure_rms_px, what fit.max_rms_px
// limits): near zero for white noise of any size, about the bend's RMS for an
// edge that is no ellipse (a harmonic of 6 periods, as a merged or dented rim).
TEST(FitEllipseRobust, StructureSeparatesShapeFromNoise) {
  std::mt19937_64 rng(777);
  const Ellipse e{800, 600, 90, 88, 20};
  for (double noise : {0.05, 0.5, 1.0}) {
    std::normal_distribution<double> N(0, noise);
    auto pts = sample(e, static_cast<int>(2 * kPi * 90));
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double phi = 2 * kPi * static_cast<double>(i) / static_cast<double>(pts.size());
      pts[i] += N(rng) * normal_at(e, phi);
    }
    const EllipseFit fit = fit_ellipse_robust(pts);
    ASSERT_TRUE(fit.ok) << fit.reason;
    EXPECT_NEAR(fit.rms_px, noise, 0.15 * noise);
    EXPECT_LT(fit.structure_rms_px, 0.2 * noise + 0.01) << "white noise " << noise;
  }
  for (double bend : {0.3, 0.8}) {
    std::normal_distribution<double> N(0, 0.05);
    auto pts = sample(e, static_cast<int>(2 * kPi * 90));
    for (std::size_t i = 0; i < pts.size(); ++i) {
      const double phi = 2 * kPi * static_cast<double>(i) / static_cast<double>(pts.size());
      pts[i] += (bend * std::sqrt(2.0) * std::sin(6 * phi) + N(rng)) * normal_at(e, phi);
    }
    const EllipseFit fit = fit_ellipse_robust(pts);
    ASSERT_TRUE(fit.ok) << fit.reason;
    EXPECT_NEAR(fit.structure_rms_px, bend, 0.25 * bend) << "bend " << bend << ", RMS " << fit.rms_px;
  }
}

TEST(FitEllipseRobust, GeometricRefinementRemovesAlgebraicBias) {
  // The algebraic (Fitzgibbon) fit shrinks noisy ellipses and, on a partial
  // arc, pulls the centre; the bias scales with sigma^2 / size. A small ellipse
  // on a 150 degree arc with sigma = 0.3 px makes it measurable in 400 trials.
  std::mt19937_64 rng(99);
  std::normal_distribution<double> N(0, 0.3);
  const Ellipse e{500, 400, 30, 25, 20};
  Stats alg_a, geo_a, alg_c, geo_c;
  FitParams alg;
  alg.geometric_refine = false;
  alg.outlier_sigma = 100;  // no rejection: compare the estimators, not the rejection
  FitParams geo = alg;
  geo.geometric_refine = true;
  const double arc = 150 * kPi / 180;
  for (int trial = 0; trial < 400; ++trial) {
    auto pts = sample(e, 200, -arc / 2, arc);
    for (auto& p : pts) p += cv::Point2d{N(rng), N(rng)};
    const EllipseFit fa = fit_ellipse_robust(pts, alg);
    const EllipseFit fg = fit_ellipse_robust(pts, geo);
    ASSERT_TRUE(fa.ok && fg.ok);
    alg_a.add(fa.ellipse.a - e.a);
    geo_a.add(fg.ellipse.a - e.a);
    // Centre error along the arc's symmetry axis (the a-axis here).
    const double th = e.angle_deg * kPi / 180;
    alg_c.add((fa.ellipse.cx - e.cx) * std::cos(th) + (fa.ellipse.cy - e.cy) * std::sin(th));
    geo_c.add((fg.ellipse.cx - e.cx) * std::cos(th) + (fg.ellipse.cy - e.cy) * std::sin(th));
  }
  std::printf("bias, 150 deg arc, sigma 0.3 px: semi-axis a  algebraic %+.4f  geometric %+.4f px (se %.4f)\n",
              alg_a.mean(), geo_a.mean(), geo_a.se());
  std::printf("                                 centre (axial) algebraic %+.4f  geometric %+.4f px (se %.4f)\n",
              alg_c.mean(), geo_c.mean(), geo_c.se());
  EXPECT_LT(std::abs(geo_a.mean()), std::abs(alg_a.mean()) / 3);
  EXPECT_LT(std::abs(geo_a.mean()), 4 * geo_a.se());
  EXPECT_LT(std::abs(geo_c.mean()), 4 * geo_c.se());
  EXPECT_GT(std::abs(alg_a.mean()), 4 * alg_a.se());  // the algebraic bias is real, not noise
}

// ---------------------------------------------------------------------------
// Outliers

TEST(FitEllipseRobust, RejectsSaltAndPepperScatter) {
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> N(0, 0.02);
  std::uniform_real_distribution<double> U(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const double a = 60 + 80 * U(rng);
    const Ellipse e{1000 + 100 * U(rng), 800 + 100 * U(rng), a, a * 0.99, 180 * U(rng)};
    auto pts = sample(e, static_cast<int>(2 * kPi * a));
    for (auto& p : pts) p += cv::Point2d{N(rng), N(rng)};
    const std::size_t n_good = pts.size();
    // 8 % spurious points anywhere in a band of +-15 px around the edge
    // (impulse noise inside the boundary band the edge detector searches).
    const int n_bad = static_cast<int>(0.08 * n_good);
    for (int k = 0; k < n_bad; ++k) {
      const double phi = 2 * kPi * U(rng), off = (U(rng) - 0.5) * 30;
      pts.push_back(on_ellipse(e, phi) + normal_at(e, phi) * off);
    }
    std::shuffle(pts.begin(), pts.end(), rng);
    const EllipseFit fit = fit_ellipse_robust(pts);
    ASSERT_TRUE(fit.ok) << fit.reason;
    EXPECT_LT(std::hypot(fit.ellipse.cx - e.cx, fit.ellipse.cy - e.cy), 0.01) << "trial " << trial;
    EXPECT_NEAR(fit.ellipse.a, e.a, 0.01);
    // Every point more than 0.5 px off the true curve is rejected.
    int missed = 0;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (ellipse_distance(e, pts[i]) > 0.5 && fit.inlier_mask[i]) ++missed;
    EXPECT_EQ(missed, 0);
    EXPECT_LT(fit.rms_px, 0.03);
  }
}

TEST(FitEllipseRobust, RejectsDustSpeckOnTheEdge) {
  std::mt19937_64 rng(77);
  std::normal_distribution<double> N(0, 0.02);
  std::uniform_real_distribution<double> U(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const double a = 50 + 100 * U(rng);
    const Ellipse e{700, 600, a, a * 0.995, 180 * U(rng)};
    const int n = static_cast<int>(2 * kPi * a);
    std::vector<cv::Point2d> pts;
    // A speck covering 20-40 consecutive edge points, displaced 1-5 px inwards
    // (dust on the ball darkens/pulls the edge) with a smooth profile.
    const int n_dust = 20 + static_cast<int>(20 * U(rng));
    const int start = static_cast<int>(n * U(rng));
    const double depth = 1 + 4 * U(rng);
    std::vector<int> is_dust(static_cast<std::size_t>(n), 0);
    for (int i = 0; i < n; ++i) {
      const double phi = 2 * kPi * i / n;
      cv::Point2d p = on_ellipse(e, phi) + cv::Point2d{N(rng), N(rng)};
      const int k = (i - start + n) % n;
      if (k < n_dust) {
        const double prof = 0.5 + 0.5 * std::sin(kPi * (k + 0.5) / n_dust);  // 0.5..1 of depth
        p -= normal_at(e, phi) * (depth * prof);
        is_dust[static_cast<std::size_t>(i)] = 1;
      }
      pts.push_back(p);
    }
    const EllipseFit fit = fit_ellipse_robust(pts);
    ASSERT_TRUE(fit.ok) << fit.reason;
    EXPECT_LT(std::hypot(fit.ellipse.cx - e.cx, fit.ellipse.cy - e.cy), 0.01) << "trial " << trial;
    int kept_dust = 0;
    for (int i = 0; i < n; ++i)
      kept_dust += is_dust[static_cast<std::size_t>(i)] && fit.inlier_mask[static_cast<std::size_t>(i)];
    EXPECT_EQ(kept_dust, 0);
  }
}

// ---------------------------------------------------------------------------
// Cross-check with OpenCV (only below 200 points: see docs/method.md section 5).

TEST(FitConic, AgreesWithOpenCvOnFewPoints) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> N(0, 0.05);
  for (const Ellipse& e : {Ellipse{320, 240, 60, 45, 25}, Ellipse{100, 90, 20, 19.5, 140}, Ellipse{50, 50, 8, 6, 80}}) {
    auto pts = sample(e, 150);
    for (auto& p : pts) p += cv::Point2d{N(rng), N(rng)};
    std::vector<cv::Point2f> pf(pts.begin(), pts.end());
    const cv::RotatedRect r1 = cv::fitEllipse(pf);
    const cv::RotatedRect r2 = cv::fitEllipseDirect(pf);
    const auto ours = fit_conic_direct(pts);
    ASSERT_TRUE(ours);
    const Ellipse oe = *ours->ellipse();
    for (const cv::RotatedRect& r : {r1, r2}) {
      // Two different algebraic fits on the same noisy data, float output:
      // agreement to a few thousandths of a pixel.
      EXPECT_NEAR(oe.cx, r.center.x, 0.005);
      EXPECT_NEAR(oe.cy, r.center.y, 0.005);
      EXPECT_NEAR(oe.a + oe.b, (r.size.width + r.size.height) / 2, 0.01);
      EXPECT_NEAR(oe.a - oe.b, std::abs(r.size.width - r.size.height) / 2, 0.02);
    }
  }
}

// ---------------------------------------------------------------------------
// Degenerate input: ok = false with a reason, never a crash or NaN.

TEST(FitEllipseRobust, DegenerateInputs) {
  auto check_fail = [](const std::vector<cv::Point2d>& pts, const char* what, FitParams prm = {}) {
    const EllipseFit f = fit_ellipse_robust(pts, prm);
    EXPECT_FALSE(f.ok) << what;
    EXPECT_FALSE(f.reason.empty()) << what;
    EXPECT_EQ(f.inlier_mask.size(), pts.size());
    EXPECT_FALSE(std::isnan(f.rms_px));
    return f.reason;
  };
  FitParams six;
  six.min_points = 6;
  std::printf("empty: %s\n", check_fail({}, "empty").c_str());
  std::printf("5 points: %s\n", check_fail(sample(Ellipse{0, 0, 10, 8, 0}, 5), "5 points", six).c_str());
  EXPECT_FALSE(fit_conic_direct(sample(Ellipse{0, 0, 10, 8, 0}, 5)));
  std::printf("below min_points: %s\n", check_fail(sample(Ellipse{0, 0, 10, 8, 0}, 20), "20 < 24").c_str());

  std::vector<cv::Point2d> line;
  for (int i = 0; i < 100; ++i) line.push_back({1000 + 0.7 * i, 500 - 0.3 * i});
  std::printf("collinear: %s\n", check_fail(line, "collinear").c_str());
  EXPECT_FALSE(fit_conic_direct(line));

  std::vector<cv::Point2d> same(50, cv::Point2d{12.5, 7.25});
  std::printf("coincident: %s\n", check_fail(same, "coincident").c_str());

  std::vector<cv::Point2d> nans(50, cv::Point2d{std::nan(""), 1.0});
  std::printf("all NaN: %s\n", check_fail(nans, "NaN").c_str());

  // NaN / inf points among good ones are ignored (and marked outliers).
  auto pts = sample(Ellipse{200, 100, 30, 20, 10}, 100);
  pts[3] = {std::nan(""), 5};
  pts[7] = {std::numeric_limits<double>::infinity(), 5};
  const EllipseFit f = fit_ellipse_robust(pts);
  ASSERT_TRUE(f.ok) << f.reason;
  EXPECT_EQ(f.inlier_mask[3], 0);
  EXPECT_EQ(f.inlier_mask[7], 0);
  EXPECT_EQ(f.inliers, 98);
  EXPECT_NEAR(f.ellipse.cx, 200, 1e-9);

  // Points on a hyperbola branch or a parabola: whatever comes out is finite.
  std::vector<cv::Point2d> hyp, par;
  for (int i = 0; i < 60; ++i) {
    const double t = -1.5 + 3.0 * i / 59;
    hyp.push_back({std::cosh(t) * 10 + 100, std::sinh(t) * 10 + 100});
    par.push_back({t * 20, t * t * 20});
  }
  for (const auto* set : {&hyp, &par}) {
    const EllipseFit g = fit_ellipse_robust(*set);
    if (g.ok) {
      EXPECT_TRUE(std::isfinite(g.ellipse.a) && std::isfinite(g.ellipse.cx) && std::isfinite(g.rms_px));
      EXPECT_GT(g.ellipse.b, 0);
    } else {
      EXPECT_FALSE(g.reason.empty());
    }
  }
}

}  // namespace
}  // namespace sphered
