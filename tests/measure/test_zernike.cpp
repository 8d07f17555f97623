// Zernike sub-pixel edge operator: masks, conventions and accuracy on edges
// rendered here by exact area coverage (no dependency on the simulator).
#include "measure/zernike.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace sphered::zernike {
namespace {

constexpr double kPi = std::numbers::pi;

// --- rendering helpers ------------------------------------------------------

// Area of {q : n.q > c0} inside the unit pixel centred on (px, py): clip the
// square (Sutherland-Hodgman) and take the polygon area. Exact.
double halfplane_coverage(double nx, double ny, double c0, double px, double py) {
  const cv::Point2d sq[4] = {{px - .5, py - .5}, {px + .5, py - .5}, {px + .5, py + .5}, {px - .5, py + .5}};
  std::vector<cv::Point2d> poly;
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d a = sq[i], b = sq[(i + 1) % 4];
    const double fa = nx * a.x + ny * a.y - c0, fb = nx * b.x + ny * b.y - c0;
    if (fa >= 0) poly.push_back(a);
    if ((fa >= 0) != (fb >= 0)) poly.push_back(a + (b - a) * (fa / (fa - fb)));
  }
  double area = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const cv::Point2d a = poly[i], b = poly[(i + 1) % poly.size()];
    area += a.x * b.y - a.y * b.x;
  }
  return std::abs(area) / 2;
}

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Straight edge n.q = c0, bright (hi) where n.q > c0. sigma > 0: Gaussian
// blurred profile, pixel-averaged with a 12 x 12 midpoint rule (smooth
// integrand). Returned as CV_32F, or quantised to CV_8U.
cv::Mat render_edge(cv::Size size, double theta, double c0, double sigma, double lo, double hi, bool u8) {
  const double nx = std::cos(theta), ny = std::sin(theta);
  cv::Mat img(size, CV_32F);
  constexpr int S = 12;
  for (int i = 0; i < size.height; ++i)
    for (int j = 0; j < size.width; ++j) {
      double cov = 0;
      if (sigma <= 0) {
        cov = halfplane_coverage(nx, ny, c0, j, i);
      } else {
        for (int a = 0; a < S; ++a)
          for (int b = 0; b < S; ++b) {
            const double x = j - 0.5 + (a + 0.5) / S, y = i - 0.5 + (b + 0.5) / S;
            cov += Phi((nx * x + ny * y - c0) / sigma);
          }
        cov /= S * S;
      }
      img.at<float>(i, j) = static_cast<float>(lo + (hi - lo) * cov);
    }
  if (!u8) return img;
  cv::Mat out;
  img.convertTo(out, CV_8U);  // rounds
  return out;
}

// Disk of radius r centred on (cx, cy): exact coverage of 1/S sub-pixels (by a
// chord integral), optionally Gaussian blurred at the fine scale, then averaged
// down to pixels (cv::INTER_AREA of an integer factor is the exact box mean).
double disk_rect_area(double cx, double cy, double r, double x0, double x1, double y0, double y1) {
  x0 -= cx, x1 -= cx, y0 -= cy, y1 -= cy;
  const double a = std::max(x0, -r), b = std::min(x1, r);
  if (a >= b) return 0;
  // Integrate the clipped chord length over x with a fine midpoint rule; the
  // sub-pixels are small, so 64 points give < 1e-7 relative error.
  constexpr int M = 64;
  double area = 0;
  for (int k = 0; k < M; ++k) {
    const double x = a + (b - a) * (k + 0.5) / M;
    const double h = std::sqrt(std::max(0.0, r * r - x * x));
    area += std::max(0.0, std::min(y1, h) - std::max(y0, -h));
  }
  return area * (b - a) / M;
}

cv::Mat render_disk(int W, double cx, double cy, double r, double sigma, double inside, double outside) {
  constexpr int S = 6;
  cv::Mat fine(W * S, W * S, CV_32F);
  const double sub = 1.0 / S;
  for (int i = 0; i < W * S; ++i)
    for (int j = 0; j < W * S; ++j) {
      const double x0 = -0.5 + j * sub, y0 = -0.5 + i * sub;
      const double dist = std::hypot(x0 + sub / 2 - cx, y0 + sub / 2 - cy);
      double cov;
      if (dist < r - sub)
        cov = 1;
      else if (dist > r + sub)
        cov = 0;
      else
        cov = disk_rect_area(cx, cy, r, x0, x0 + sub, y0, y0 + sub) * S * S;
      fine.at<float>(i, j) = static_cast<float>(outside + (inside - outside) * cov);
    }
  if (sigma > 0) cv::GaussianBlur(fine, fine, cv::Size(0, 0), sigma * S, sigma * S, cv::BORDER_REPLICATE);
  cv::Mat img, out;
  cv::resize(fine, img, cv::Size(W, W), 0, 0, cv::INTER_AREA);
  img.convertTo(out, CV_8U);
  return out;
}

std::vector<cv::Point> band_of_line(cv::Size size, double nx, double ny, double c0, double half_width) {
  std::vector<cv::Point> c;
  for (int i = 0; i < size.height; ++i)
    for (int j = 0; j < size.width; ++j)
      if (std::abs(nx * j + ny * i - c0) <= half_width) c.push_back({j, i});
  return c;
}

struct ErrorStats {
  double sum = 0, sum2 = 0, max_abs = 0;
  int n = 0;
  void add(double e) {
    sum += e;
    sum2 += e * e;
    max_abs = std::max(max_abs, std::abs(e));
    ++n;
  }
  double mean() const { return n ? sum / n : 0; }
  double rms() const { return n ? std::sqrt(sum2 / n) : 0; }
};

// Straight edges at random sub-pixel offsets and angles over the full circle.
struct LineRun {
  ErrorStats err;
  double sigma_est = 0;
  int calls = 0, accepted = 0;
};

LineRun run_lines(const EdgeParams& p, double sigma, bool u8, int n_angles, unsigned seed) {
  EdgeDetector det(p);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  LineRun run;
  const cv::Size size(48, 48);
  for (int t = 0; t < n_angles; ++t) {
    const double th = 2 * kPi * (t + U(rng)) / n_angles;
    const double nx = std::cos(th), ny = std::sin(th);
    const double c0 = nx * 24 + ny * 24 + U(rng) - 0.5;
    const cv::Mat img = render_edge(size, th, c0, sigma, 40, 200, u8);
    const auto cand = band_of_line(size, nx, ny, c0, 2.5);
    std::vector<EdgePoint> out;
    const EdgeStats st = det.detect(img, cand, out);
    run.sigma_est += st.blur_sigma_px;
    ++run.calls;
    run.accepted += st.accepted;
    for (const EdgePoint& e : out) {
      run.err.add(nx * e.x + ny * e.y - c0);
      // Normals point from dark to bright, i.e. along +n.
      EXPECT_GT(e.nx * nx + e.ny * ny, 0.999);
    }
  }
  run.sigma_est /= run.calls;
  return run;
}

// --- masks -------------------------------------------------------------------

TEST(ZernikeMasks, ReferenceValuesN7) {
  const MaskSet m = make_masks(7);
  ASSERT_EQ(m.N, 7);
  EXPECT_NEAR(m.M00.at<double>(3, 3), 4.0 / 49.0, 1e-12);
  EXPECT_NEAR(std::abs(m.M00.at<double>(0, 1)), 0.0287, 1e-4);
  EXPECT_NEAR(std::abs(m.M11re.at<double>(3, 6)), 0.0690, 1e-4);
  EXPECT_NEAR(std::abs(m.M20.at<double>(3, 3)), 0.0794, 1e-4);
  EXPECT_NEAR(std::abs(m.M31re.at<double>(3, 1)), 0.0438, 1e-4);
  EXPECT_NEAR(std::abs(m.M40.at<double>(3, 3)), 0.0751, 1e-4);
}

TEST(ZernikeMasks, ReferenceValuesN9) {
  const MaskSet m = make_masks(9);
  EXPECT_NEAR(m.M00.at<double>(4, 4), 4.0 / 81.0, 1e-12);
  EXPECT_NEAR(std::abs(m.M11re.at<double>(4, 8)), 0.0435, 1e-4);
  EXPECT_NEAR(std::abs(m.M20.at<double>(4, 4)), 0.0486, 1e-4);
  EXPECT_NEAR(std::abs(m.M31re.at<double>(4, 1)), 0.0203, 1e-4);
  EXPECT_NEAR(std::abs(m.M40.at<double>(4, 4)), 0.0470, 1e-4);
}

TEST(ZernikeMasks, IntegralsOverTheDiskAreExact) {
  for (int N : {5, 7, 9, 11}) {
    const MaskSet m = make_masks(N);
    // Sum of M00 is the disk area; every other polynomial is orthogonal to 1.
    EXPECT_NEAR(cv::sum(m.M00)[0], kPi, 1e-10) << N;
    for (const cv::Mat* k : {&m.M11re, &m.M11im, &m.M20, &m.M31re, &m.M31im, &m.M40})
      EXPECT_NEAR(cv::sum(*k)[0], 0.0, 1e-10) << N;
    // Conjugate x - iy with y down: Re M11 grows to the right, Im M11 grows upward.
    EXPECT_GT(m.M11re.at<double>(N / 2, N - 1), 0);
    EXPECT_GT(m.M11im.at<double>(0, N / 2), 0);
    EXPECT_LT(m.M11im.at<double>(N - 1, N / 2), 0);
    // sum x * M11re = integral of x^2 over the disk of area-integrated cells, ~ pi/4.
    EXPECT_NEAR(m.M11re.at<double>(N / 2, N / 2), 0.0, 1e-12);
  }
}

TEST(ZernikeMasks, RejectsInvalidWindows) {
  EXPECT_THROW(make_masks(8), std::invalid_argument);
  EXPECT_THROW(make_masks(1), std::invalid_argument);
  EdgeParams p;
  p.op = Operator::classic;
  p.window = 6;
  EXPECT_THROW(EdgeDetector{p}, std::invalid_argument);
}

// --- moments and conventions ---------------------------------------------------

TEST(ZernikeMoments, MatchFilter2DCorrelation) {
  std::mt19937 rng(7);
  cv::Mat img(21, 21, CV_64F);
  cv::randu(img, 0.0, 255.0);
  const MaskSet m = make_masks(7);
  const cv::Point p(10, 9);
  const Moments z = moments_at(img, m, p);
  cv::Mat f;
  cv::filter2D(img, f, CV_64F, m.M20, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  EXPECT_NEAR(z.Z20, f.at<double>(p), 1e-9);
  cv::filter2D(img, f, CV_64F, m.M11im, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  EXPECT_NEAR(z.Z11.imag(), f.at<double>(p), 1e-9);
  cv::filter2D(img, f, CV_64F, m.M31re, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  EXPECT_NEAR(z.Z31.real(), f.at<double>(p), 1e-9);
  // Outside the image: zeros, no crash.
  const Moments outside = moments_at(img, m, {1, 1});
  EXPECT_EQ(outside.Z00, 0.0);
}

TEST(ZernikeMoments, AxisAlignedStepGivesTheExactOffset) {
  // An edge parallel to a pixel column inside the centre pixel: the
  // area-integrated masks make Z20/Z'11 = l exactly (point-sampled masks or the
  // (n+1)/pi normalisation would not).
  const MaskSet m7 = make_masks(7), m9 = make_masks(9);
  for (double d : {-0.45, -0.2, 0.0, 0.13, 0.37}) {
    const cv::Mat img = render_edge({21, 21}, 0.0, 10 + d, 0.0, 0.0, 1.0, false);
    for (const MaskSet* m : {&m7, &m9}) {
      const Moments z = moments_at(img, *m, {10, 10});
      const double l = z.Z20 / std::abs(z.Z11);
      EXPECT_NEAR(l * m->N / 2.0, d, 1e-6) << "N=" << m->N;
      EXPECT_GT(z.Z11.real(), 0);  // bright to the right
      EXPECT_NEAR(z.Z11.imag(), 0, 1e-9);
      // Step height: k = 3 Z'11 / (2 (1 - l^2)^(3/2)) = 1, less the 1-3 % the
      // partially covered pixel column takes off Z'11 (it acts like a slight blur).
      EXPECT_NEAR(1.5 * std::abs(z.Z11) / std::pow(1 - l * l, 1.5), 1.0, 0.035);
    }
  }
}

TEST(ZernikeEdges, EdgeToTheRightGivesPositiveOffsetAlongPlusX) {
  for (Operator op : {Operator::classic, Operator::improved}) {
    EdgeParams p;
    p.op = op;
    p.ramp_correction = false;
    p.curvature_correction = false;
    EdgeDetector det(p);
    const cv::Mat img = render_edge({21, 21}, 0.0, 10.3, 0.0, 30, 220, true);
    const std::vector<cv::Point> cand = {{10, 10}};
    std::vector<EdgePoint> out;
    const EdgeStats st = det.detect(img, cand, out);
    ASSERT_EQ(st.accepted, 1) << to_string(op);
    EXPECT_NEAR(out[0].nx, 1.0, 1e-6);
    EXPECT_NEAR(out[0].ny, 0.0, 1e-6);
    EXPECT_NEAR(out[0].offset_px, 0.3, 0.01);
    EXPECT_NEAR(out[0].x, 10.3, 0.01);
    EXPECT_NEAR(out[0].y, 10.0, 1e-6);
    EXPECT_NEAR(out[0].contrast, 190, 190 * 0.025);  // step model: pixel sampling takes ~2 %
    // Bright on top (smaller y): the normal points to -y.
    const cv::Mat up = render_edge({21, 21}, -kPi / 2, -9.8, 0.0, 30, 220, true);
    out.clear();
    ASSERT_EQ(det.detect(up, cand, out).accepted, 1);
    EXPECT_NEAR(out[0].ny, -1.0, 1e-6);
    EXPECT_NEAR(out[0].y, 9.8, 0.01);
  }
}

// --- accuracy on straight edges ------------------------------------------------

TEST(ZernikeEdges, ClassicOnSharpEdgesIsUnbiased) {
  EdgeParams p;
  p.op = Operator::classic;
  p.ramp_correction = false;
  p.curvature_correction = false;
  const LineRun r = run_lines(p, 0.0, false, 24, 1);
  ASSERT_GT(r.accepted, 1000);
  // No bias; the per-point scatter is the staircase of an exactly pixelated
  // oblique edge (exact for axis-aligned edges, see above).
  EXPECT_LT(std::abs(r.err.mean()), 0.002);
  EXPECT_LT(r.err.rms(), 0.03);
  EXPECT_LT(r.err.max_abs, 0.07);
}

TEST(ZernikeEdges, BlurShrinksTheStepEstimateAndTheRampCorrectionUndoesIt) {
  EdgeParams step;
  step.op = Operator::classic;
  step.ramp_correction = false;
  step.curvature_correction = false;
  EdgeParams ramp = step;
  ramp.ramp_correction = true;
  const LineRun a = run_lines(step, 1.0, true, 12, 2);
  const LineRun b = run_lines(ramp, 1.0, true, 12, 2);
  EXPECT_GT(a.err.rms(), 0.1);  // ~28 % shrinkage of offsets up to 0.75 px
  EXPECT_LT(b.err.rms(), 0.01);
  EXPECT_LT(std::abs(b.err.mean()), 0.002);
}

class BlurredLines : public ::testing::TestWithParam<double> {};

TEST_P(BlurredLines, ImprovedWithEstimatedWidthIsAccurate) {
  const double sigma = GetParam();
  EdgeParams p;  // improved, ramp correction, width estimated from the data
  const LineRun r = run_lines(p, sigma, true, 16, 3);
  ASSERT_GT(r.accepted, 700);
  EXPECT_LT(std::abs(r.err.mean()), 0.002) << "sigma " << sigma;
  EXPECT_LT(r.err.rms(), sigma < 1.25 ? 0.008 : 0.018) << "sigma " << sigma;
  EXPECT_LT(r.err.max_abs, sigma < 1.25 ? 0.03 : 0.05) << "sigma " << sigma;
  // The width estimate (pixel area sampling removed) is close to the blur.
  EXPECT_NEAR(r.sigma_est, sigma, 0.08) << "sigma " << sigma;
}

INSTANTIATE_TEST_SUITE_P(Sigmas, BlurredLines, ::testing::Values(0.5, 1.0, 1.5));

TEST(ZernikeEdges, FixedWidthMatchesEstimatedWidth) {
  // The estimate reports edge_width_px; feeding it back as a fixed width gives
  // the same points.
  const double th = 0.4, nx = std::cos(th), ny = std::sin(th), c0 = nx * 24 + ny * 24 + 0.2;
  const cv::Mat img = render_edge({48, 48}, th, c0, 1.1, 40, 200, true);
  const auto cand = band_of_line({48, 48}, nx, ny, c0, 2.5);
  EdgeDetector est{EdgeParams{}};
  std::vector<EdgePoint> a, b;
  const EdgeStats sa = est.detect(img, cand, a);
  ASSERT_TRUE(sa.width_estimated);
  EdgeParams fixed;
  fixed.edge_width_px = sa.edge_width_px;
  const EdgeStats sb = EdgeDetector{fixed}.detect(img, cand, b);
  EXPECT_FALSE(sb.width_estimated);
  EXPECT_NEAR(sb.edge_width_px, sa.edge_width_px, 1e-12);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i].x, b[i].x, 1e-9);
}

// --- circles: curvature ----------------------------------------------------------

TEST(ZernikeEdges, BlurredCircleRadiusIsUnbiasedWithCurvatureCorrection) {
  const int W = 150;
  const double cx = 75.3, cy = 74.8, rho = 60;
  const cv::Mat img = render_disk(W, cx, cy, rho, 1.2, 200, 40);
  std::vector<cv::Point> cand;
  for (int i = 0; i < W; ++i)
    for (int j = 0; j < W; ++j)
      if (std::abs(std::hypot(j - cx, i - cy) - rho) <= 3) cand.push_back({j, i});
  auto radial = [&](bool curvature, Operator op) {
    EdgeParams p;
    p.op = op;
    p.curvature_correction = curvature;
    std::vector<EdgePoint> out;
    EdgeDetector(p).detect(img, cand, out);
    ErrorStats e;
    for (const EdgePoint& q : out) {
      e.add(std::hypot(q.x - cx, q.y - cy) - rho);
      if (curvature) {
        EXPECT_NEAR(q.curvature, 1 / rho, 0.25 / rho);  // bright side convex: > 0
      }
    }
    return e;
  };
  for (Operator op : {Operator::classic, Operator::improved}) {
    const ErrorStats with = radial(true, op), without = radial(false, op);
    ASSERT_GT(with.n, 400);
    // Uncorrected, the curved edge comes out too far on the dark side:
    // (N/2)^2 / (10 rho) for the step term plus sigma^2 / (2 rho) from the blur.
    EXPECT_GT(without.mean(), 0.015) << to_string(op);
    EXPECT_LT(std::abs(with.mean()), 0.002) << to_string(op);
    EXPECT_LT(with.rms(), 0.01) << to_string(op);
  }
}

// --- rejection ---------------------------------------------------------------------

TEST(ZernikeEdges, LowContrastStepIsRejected) {
  const double th = 0.3, nx = std::cos(th), ny = std::sin(th), c0 = nx * 20 + ny * 20;
  const auto cand = band_of_line({40, 40}, nx, ny, c0, 2);
  for (Operator op : {Operator::classic, Operator::improved}) {
    EdgeParams p;
    p.op = op;
    p.min_contrast = 8;
    EdgeDetector det(p);
    std::vector<EdgePoint> out;
    const EdgeStats weak = det.detect(render_edge({40, 40}, th, c0, 0.8, 100, 105, false), cand, out);
    EXPECT_EQ(weak.accepted, 0) << to_string(op);
    EXPECT_GT(weak.rejected_contrast, 0);
    const EdgeStats strong = det.detect(render_edge({40, 40}, th, c0, 0.8, 100, 120, false), cand, out);
    EXPECT_GT(strong.accepted, 20) << to_string(op);
    for (const EdgePoint& e : out) EXPECT_NEAR(e.contrast, 20, 1.0);
  }
}

TEST(ZernikeEdges, WindowsLeavingTheImageAreSkipped) {
  const cv::Mat img = render_edge({30, 30}, 0.0, 1.2, 0.8, 20, 200, true);
  std::vector<cv::Point> cand;
  for (int y = -2; y < 32; ++y)
    for (int x = -2; x < 6; ++x) cand.push_back({x, y});
  for (Operator op : {Operator::classic, Operator::improved}) {
    EdgeParams p;
    p.op = op;
    std::vector<EdgePoint> out;
    const EdgeStats st = EdgeDetector(p).detect(img, cand, out);
    EXPECT_EQ(st.candidates, static_cast<int>(cand.size()));
    EXPECT_GT(st.skipped_border, 0);
    // Both need a 9x9 window here: improved for l3, classic for its width
    // estimate (the partner window N + 2).
    for (const EdgePoint& e : out) EXPECT_GE(std::lround(e.x - e.offset_px * e.nx), 4);
  }
  // Tiny and unsupported images: nothing measured, no crash.
  std::vector<EdgePoint> out;
  const cv::Mat tiny(5, 5, CV_8U, cv::Scalar(9));
  EXPECT_EQ(EdgeDetector().detect(tiny, std::vector<cv::Point>{{2, 2}}, out).accepted, 0);
  const cv::Mat color(20, 20, CV_8UC3, cv::Scalar(9, 9, 9));
  EXPECT_EQ(EdgeDetector().detect(color, std::vector<cv::Point>{{10, 10}}, out).accepted, 0);
  EXPECT_TRUE(out.empty());
}

TEST(ZernikeEdges, ConsistencyChecksRejectSaltAndPepperWindows) {
  // Blurred straight edges with 1 % salt-and-pepper pixels: about half of all
  // 9x9 windows hold an impulse. Count accepted points more than 0.05 px off.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  EdgeParams classic;
  classic.op = Operator::classic;
  classic.curvature_correction = false;
  EdgeParams improved;
  improved.curvature_correction = false;
  const EdgeDetector dc(classic), di(improved);
  int acc_c = 0, bad_c = 0, acc_i = 0, bad_i = 0, clean_i = 0;
  ErrorStats err_i;
  const cv::Size size(40, 40);
  for (int t = 0; t < 12; ++t) {
    const double th = 2 * kPi * (t + U(rng)) / 12, nx = std::cos(th), ny = std::sin(th);
    const double c0 = nx * 20 + ny * 20 + U(rng) - 0.5;
    cv::Mat img = render_edge(size, th, c0, 1.1, 60, 180, true);
    const auto cand = band_of_line(size, nx, ny, c0, 2.5);
    std::vector<EdgePoint> out;
    clean_i += di.detect(img, cand, out).accepted;
    for (int i = 0; i < size.height; ++i)
      for (int j = 0; j < size.width; ++j)
        if (U(rng) < 0.01) img.at<std::uint8_t>(i, j) = U(rng) < 0.5 ? 0 : 255;
    out.clear();
    dc.detect(img, cand, out);
    for (const EdgePoint& e : out) {
      ++acc_c;
      if (std::abs(nx * e.x + ny * e.y - c0) > 0.05) ++bad_c;
    }
    out.clear();
    di.detect(img, cand, out);
    for (const EdgePoint& e : out) {
      ++acc_i;
      const double d = nx * e.x + ny * e.y - c0;
      err_i.add(d);
      if (std::abs(d) > 0.05) ++bad_i;
    }
  }
  std::printf(
      "1%% salt/pepper: classic accepts %d (%d > 0.05 px), improved %d (%d > 0.05 px, RMS %.4f px); "
      "improved on the clean images %d\n",
      acc_c, bad_c, acc_i, bad_i, err_i.rms(), clean_i);
  ASSERT_GT(acc_c, 0);
  ASSERT_GT(acc_i, clean_i / 5);  // a useful share survives
  EXPECT_GT(bad_c, acc_c / 3);    // the classic operator takes corrupted windows
  EXPECT_LT(bad_i * 10, acc_i);   // the improved one rejects nearly all of them
  EXPECT_LT(bad_i * 5, bad_c);
  EXPECT_LT(std::abs(err_i.mean()), 0.01);
}

}  // namespace
}  // namespace sphered::zernike
