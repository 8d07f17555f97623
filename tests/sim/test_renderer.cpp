// The renderer is the ground truth for every accuracy test, so it is checked
// here against independent computations: analytic areas, the paper's closed
// forms, the camera model's own projection, brute-force sampling and symmetry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "sim/renderer.hpp"

namespace {

using namespace sphered;
using namespace sphered::sim;

constexpr double kPi = std::numbers::pi;

// Pinhole camera, no distortion, principal point at the image centre.
CameraModel centred_camera(cv::Size size, double f = 2300) {
  CameraModel c;
  c.fx = c.fy = f;
  c.cx = (size.width - 1) / 2.0;
  c.cy = (size.height - 1) / 2.0;
  c.image_size = size;
  return c;
}

SceneSpec small_scene(cv::Size size = {800, 600}) {
  SceneSpec s;
  s.size = size;
  s.camera = centred_camera(size);
  return s;
}

// Coverage in [0, 1] from a noiseless float render.
cv::Mat coverage(const cv::Mat& img, double bg, double fg) {
  cv::Mat c;
  img.convertTo(c, CV_64F, 1.0 / (fg - bg), -bg / (fg - bg));
  return c;
}

double max_abs_diff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

TEST(Renderer, LookNamesRoundTrip) {
  for (Look l : {Look::bright, Look::backlit, Look::lambert}) {
    auto back = look_from_string(to_string(l));
    ASSERT_TRUE(back.has_value());
    EXPECT_EQ(*back, l);
  }
  EXPECT_STREQ(to_string(Look::backlit), "backlit");
  EXPECT_FALSE(look_from_string("shiny").has_value());
}

TEST(Renderer, PaperCamera) {
  const CameraModel c = paper_camera();
  EXPECT_DOUBLE_EQ(c.fx, 2303.012);
  EXPECT_DOUBLE_EQ(c.fy, 2303.633);
  EXPECT_DOUBLE_EQ(c.cx, 1344.870);
  EXPECT_DOUBLE_EQ(c.cy, 1010.973);
  EXPECT_DOUBLE_EQ(c.dist[0], -0.123);
  EXPECT_DOUBLE_EQ(c.dist[1], 0.132);
  EXPECT_DOUBLE_EQ(c.dist[2], -0.000382);
  EXPECT_DOUBLE_EQ(c.dist[3], -0.000755);
  EXPECT_DOUBLE_EQ(c.dist[4], 0.027);
  ASSERT_TRUE(c.image_size.has_value());
  EXPECT_EQ(*c.image_size, cv::Size(2592, 1944));
}

TEST(EllipseImage, CoverageSumIsAnalyticArea) {
  for (int deg = 0; deg < 180; deg += 15) {
    EllipseImageSpec spec;
    spec.ellipse = {70.3, 69.8, 41.7, 23.2, static_cast<double>(deg)};
    spec.blur_ksize = 0;
    const cv::Mat cov = coverage(render_ellipse_image_float(spec), spec.background, spec.foreground);
    const double area = kPi * spec.ellipse.a * spec.ellipse.b;
    EXPECT_NEAR(cv::sum(cov)[0], area, 1e-4 * area) << deg << " deg";
    double lo, hi;
    cv::minMaxLoc(cov, &lo, &hi);
    EXPECT_GE(lo, 0.0);
    EXPECT_LE(hi, 1.0 + 1e-7);
  }
}

TEST(EllipseImage, BlurKeepsAreaAndCentre) {
  EllipseImageSpec spec;
  spec.size = {280, 280};
  spec.ellipse = {140, 140, 80, 55, 30};
  spec.blur_ksize = 5;
  const cv::Mat cov = coverage(render_ellipse_image_float(spec), spec.background, spec.foreground);
  EXPECT_NEAR(cv::sum(cov)[0], kPi * 80 * 55, 1e-4 * kPi * 80 * 55);
  const cv::Moments m = cv::moments(cov);
  EXPECT_NEAR(m.m10 / m.m00, 140.0, 1e-4);  // OpenCV pixel centres: top-left pixel centre is (0, 0)
  EXPECT_NEAR(m.m01 / m.m00, 140.0, 1e-4);
  // The blur softens the step: the pixel straddling the edge is neither level.
  const cv::Mat img8 = render_ellipse_image(spec);
  EXPECT_EQ(img8.type(), CV_8UC1);
  EXPECT_EQ(img8.at<uchar>(140, 140), 200);
  EXPECT_EQ(img8.at<uchar>(0, 0), 20);
}

TEST(EllipseImage, EveryRowHoldsTheExactAreaOfItsStrip) {
  // The covered area of pixel row y is the ellipse's area between y - 1/2 and
  // y + 1/2, in closed form: an independent, exact check of the coverage.
  EllipseImageSpec spec;
  spec.ellipse = {70.25, 69.6, 50.3, 30.1, 20};
  spec.blur_ksize = 0;
  const cv::Mat cov = coverage(render_ellipse_image_float(spec), spec.background, spec.foreground);
  const Ellipse& e = spec.ellipse;
  const double th = e.angle_deg * kPi / 180, c = std::cos(th), s = std::sin(th);
  const double M00 = c * c / (e.a * e.a) + s * s / (e.b * e.b), M01 = c * s * (1 / (e.a * e.a) - 1 / (e.b * e.b)),
               M11 = s * s / (e.a * e.a) + c * c / (e.b * e.b);
  // Chord at height t above the centre: (2 / M00) sqrt(M00 - D t^2), D = det M.
  const double D = M00 * M11 - M01 * M01, tmax = std::sqrt(M00 / D);
  const auto primitive = [&](double t) {  // integral of the chord from 0 to t
    t = std::clamp(t, -tmax, tmax);
    const double root = std::sqrt(std::max(M00 - D * t * t, 0.0));
    return (2 / M00) * (0.5 * t * root + M00 / (2 * std::sqrt(D)) * std::asin(t / tmax));
  };
  double worst = 0, total = 0;
  for (int y = 0; y < spec.size.height; ++y) {
    const double expect = primitive(y + 0.5 - e.cy) - primitive(y - 0.5 - e.cy);
    worst = std::max(worst, std::abs(cv::sum(cov.row(y))[0] - expect));
    total += expect;
  }
  EXPECT_NEAR(total, kPi * e.a * e.b, 1e-9);  // the reference itself is right
  EXPECT_LT(worst, 1e-3);
}

TEST(Spheres, CoverageSumIsTruthEllipseArea) {
  SceneSpec s = small_scene();
  s.spheres = {{{30, 20, 300}, 14}, {{-25, -10, 260}, 12}};
  std::vector<SphereTruth> truth;
  const cv::Mat cov = coverage(render_spheres_float(s, &truth), s.background, s.foreground);
  ASSERT_EQ(truth.size(), 2u);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    ASSERT_TRUE(truth[i].imaged);
    ASSERT_TRUE(truth[i].fully_visible);
    const Ellipse& e = truth[i].ellipse_undistorted;
    const double area = kPi * e.a * e.b;
    const cv::Rect box(truth[i].bbox.x - 2, truth[i].bbox.y - 2, truth[i].bbox.width + 4, truth[i].bbox.height + 4);
    EXPECT_NEAR(cv::sum(cov(box))[0], area, 1e-4 * area) << i;
    // Nothing outside the bounding box.
    cv::Mat outside = cov.clone();
    cv::Mat(truth[i].bbox.size(), CV_64F, cv::Scalar(0)).copyTo(outside(truth[i].bbox));
    const SphereTruth& other = truth[1 - i];
    cv::Mat(other.bbox.size(), CV_64F, cv::Scalar(0)).copyTo(outside(other.bbox));
    EXPECT_EQ(cv::countNonZero(cv::abs(outside) > 1e-9), 0);
  }
}

TEST(Spheres, AnisotropicFocalLengthsKeepAreaAndCentre) {
  // fx != fy: the cone section is stretched by K; the truth must follow.
  SceneSpec s = small_scene();
  s.camera.fx = 2250;
  s.camera.fy = 2360;
  const cv::Vec3d X(25, -18, 290);
  const double R = 14;
  s.spheres = {{X, R}};
  std::vector<SphereTruth> truth;
  const cv::Mat cov = coverage(render_spheres_float(s, &truth), s.background, s.foreground);
  const Ellipse& e = truth[0].ellipse_undistorted;
  const double k = X[2] / (X[2] * X[2] - R * R);  // normalised ellipse centre = k (X, Y)
  EXPECT_NEAR(e.cx, s.camera.cx + s.camera.fx * k * X[0], 1e-8);
  EXPECT_NEAR(e.cy, s.camera.cy + s.camera.fy * k * X[1], 1e-8);
  EXPECT_NEAR(cv::sum(cov)[0], kPi * e.a * e.b, 1e-4 * kPi * e.a * e.b);
  const cv::Moments m = cv::moments(cov);
  EXPECT_NEAR(m.m10 / m.m00, e.cx, 1e-3);
  EXPECT_NEAR(m.m01 / m.m00, e.cy, 1e-3);
}

TEST(Spheres, OnAxisSphereIsMirrorSymmetric) {
  SceneSpec s = small_scene({400, 300});
  s.look = Look::lambert;
  s.spheres = {{{0, 0, 300}, 14}};
  const cv::Mat img = render_spheres_float(s);
  cv::Mat lr, ud;
  cv::flip(img, lr, 1);
  cv::flip(img, ud, 0);
  EXPECT_LT(max_abs_diff(img, lr), 1e-4);
  EXPECT_LT(max_abs_diff(img, ud), 1e-4);
}

TEST(Spheres, MirroredSpheresRenderMirroredImages) {
  SceneSpec a = small_scene();
  a.look = Look::lambert;
  a.spheres = {{{33, 17, 280}, 14}};
  SceneSpec b = a;
  b.spheres = {{{-33, 17, 280}, 14}};
  cv::Mat ia = render_spheres_float(a), ib = render_spheres_float(b), flipped;
  cv::flip(ib, flipped, 1);
  EXPECT_LT(max_abs_diff(ia, flipped), 1e-4);
  EXPECT_GT(max_abs_diff(ia, ib), 100);  // and they are not the same image
}

TEST(Spheres, TruthMatchesThePapersClosedForms) {
  const double f = 2303.0, R = 14;
  SceneSpec s;
  s.camera.fx = s.camera.fy = f;
  s.camera.cx = 1344.87;
  s.camera.cy = 1010.97;
  const std::vector<cv::Vec3d> centres = {{0, 0, 300}, {44, 0, 300}, {44, -30, 310}, {-120, 85, 280}, {5, 160, 350}};
  for (const auto& X : centres) s.spheres.push_back({X, R});
  std::vector<SphereTruth> truth;
  s.supersample = 2;  // the truth does not depend on it; keep the render cheap
  render_spheres_float(s, &truth);
  for (std::size_t i = 0; i < centres.size(); ++i) {
    const cv::Vec3d X = centres[i];
    const double Z = X[2], rho = std::hypot(X[0], X[1]), sq = X.dot(X) - R * R;
    const SphereTruth& t = truth[i];
    // o_B = (X f / Z, Y f / Z), o_e = (X Z f / (Z^2 - r^2), Y Z f / (Z^2 - r^2)) about the principal point.
    EXPECT_NEAR(t.projected_center_px.x, s.camera.cx + X[0] * f / Z, 1e-9);
    EXPECT_NEAR(t.projected_center_px.y, s.camera.cy + X[1] * f / Z, 1e-9);
    const Ellipse& e = t.ellipse_undistorted;
    EXPECT_NEAR(e.cx, s.camera.cx + X[0] * Z * f / (Z * Z - R * R), 1e-8) << i;
    EXPECT_NEAR(e.cy, s.camera.cy + X[1] * Z * f / (Z * Z - R * R), 1e-8) << i;
    const double offset = std::hypot(e.cx - t.projected_center_px.x, e.cy - t.projected_center_px.y);
    EXPECT_NEAR(offset, f * R * R * rho / (Z * (Z * Z - R * R)), 1e-8) << i;
    // Semi-axes of the cone section: a = f R sqrt(|X|^2 - r^2) / (Z^2 - r^2) (radial), b = f R / sqrt(Z^2 - r^2).
    EXPECT_NEAR(e.a, f * R * std::sqrt(sq) / (Z * Z - R * R), 1e-8) << i;
    EXPECT_NEAR(e.b, f * R / std::sqrt(Z * Z - R * R), 1e-8) << i;
    if (rho > 0) {
      double radial = std::atan2(X[1], X[0]) * 180 / kPi;
      if (radial < 0) radial += 180;
      EXPECT_NEAR(std::fmod(e.angle_deg - radial + 180 + 90, 180) - 90, 0, 1e-6) << i;
    }
    // The conic and the ellipse describe the same curve.
    const Conic& c = t.conic_undistorted;
    const double scale = std::abs(c.F) + 1e-300;
    for (int k = 0; k < 16; ++k) {
      const double ph = 2 * kPi * k / 16, th = e.angle_deg * kPi / 180;
      const double u = e.a * std::cos(ph), v = e.b * std::sin(ph);
      const double x = e.cx + u * std::cos(th) - v * std::sin(th), y = e.cy + u * std::sin(th) + v * std::cos(th);
      const double val = c.A * x * x + c.B * x * y + c.C * y * y + c.D * x + c.E * y + c.F;
      EXPECT_LT(std::abs(val) / scale, 1e-9);
    }
  }
  // The paper's worked example: f = 2303 px, r0 = 14 mm, Z = 300 mm, 44 mm off axis -> about 0.74 px.
  EXPECT_NEAR(std::hypot(truth[1].ellipse_undistorted.cx - truth[1].projected_center_px.x,
                         truth[1].ellipse_undistorted.cy - truth[1].projected_center_px.y),
              0.74, 0.005);
}

TEST(Spheres, DistortedCentreIsCameraProjection) {
  SceneSpec s;
  s.camera = paper_camera();
  s.supersample = 2;
  s.spheres = {{{-110, -80, 300}, 14}, {{90, 60, 320}, 14}};
  std::vector<SphereTruth> truth;
  render_spheres_float(s, &truth);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const cv::Point2d p = s.camera.project(s.spheres[i].center_mm);
    EXPECT_NEAR(truth[i].projected_center_distorted_px.x, p.x, 1e-9);
    EXPECT_NEAR(truth[i].projected_center_distorted_px.y, p.y, 1e-9);
    // Distortion moves the centre: the two truths must differ here.
    EXPECT_GT(cv::norm(truth[i].projected_center_distorted_px - truth[i].projected_center_px), 1.0);
  }
}

// Distorted silhouette points from the truth ellipse: undistorted px ->
// normalised -> CameraModel::distort_normalized.
struct Outline {
  const CameraModel& cam;
  const Ellipse& e;
  cv::Point2d at(double ph) const {
    const double th = e.angle_deg * kPi / 180;
    const double u = e.a * std::cos(ph), v = e.b * std::sin(ph);
    const cv::Point2d und(e.cx + u * std::cos(th) - v * std::sin(th), e.cy + u * std::sin(th) + v * std::cos(th));
    return cam.distort_normalized(cam.normalized_from_pixel(und));
  }
};

// Where the distorted truth outline crosses the row y = level (axis 0) or the
// column x = level (axis 1), between parameters p0 and p1 that bracket it;
// returns the other coordinate of the crossing.
double crossing(const Outline& o, int axis, double level, double p0, double p1) {
  auto f = [&](double ph) { return (axis == 0 ? o.at(ph).y : o.at(ph).x) - level; };
  double f0 = f(p0);
  for (int it = 0; it < 60; ++it) {
    const double pm = 0.5 * (p0 + p1), fm = f(pm);
    if ((fm < 0) == (f0 < 0))
      p0 = pm, f0 = fm;
    else
      p1 = pm;
  }
  const cv::Point2d q = o.at(0.5 * (p0 + p1));
  return axis == 0 ? q.x : q.y;
}

TEST(Spheres, DistortedTruthOutlineLiesOnRenderedHalfCoverage) {
  // For each pixel row (column) across a steep (flat) part of the outline, the
  // summed coverage from a fully-inside to a fully-outside pixel places the
  // edge exactly (averaged over the row height); it must agree with the truth
  // outline distorted by the camera model.
  SceneSpec s;
  s.camera = paper_camera();
  s.spheres = {{{-110, -80, 300}, 14}};  // upper left: strong distortion and eccentricity
  std::vector<SphereTruth> truth;
  const cv::Mat cov = coverage(render_spheres_float(s, &truth), s.background, s.foreground);
  ASSERT_TRUE(truth[0].fully_visible);
  const Outline o{s.camera, truth[0].ellipse_undistorted};
  const int n = 4096;
  std::vector<cv::Point2d> pts(n);
  for (int k = 0; k < n; ++k) pts[static_cast<std::size_t>(k)] = o.at(2 * kPi * k / n);
  double sum = 0, worst = 0;
  int count = 0;
  for (int axis = 0; axis < 2; ++axis) {  // 0: rows (edge crosses y = level), 1: columns
    for (int k = 0; k < n; ++k) {
      const cv::Point2d a = pts[static_cast<std::size_t>(k)], b = pts[static_cast<std::size_t>((k + 1) % n)];
      const double va = axis == 0 ? a.y : a.x, vb = axis == 0 ? b.y : b.x;
      const double level = std::ceil(std::min(va, vb));
      if (!(level <= std::max(va, vb)) || level == std::max(va, vb)) continue;
      const cv::Point2d d = b - a;
      const bool steep = axis == 0 ? std::abs(d.x) <= std::abs(d.y) : std::abs(d.y) <= std::abs(d.x);
      if (!steep) continue;
      const double edge = crossing(o, axis, level, 2 * kPi * k / n, 2 * kPi * (k + 1) / n);
      const int lvl = static_cast<int>(level), centre = static_cast<int>(std::lround(edge));
      auto c_at = [&](int i) { return axis == 0 ? cov.at<double>(lvl, i) : cov.at<double>(i, lvl); };
      const int i0 = centre - 5, i1 = centre + 5;
      double total = 0;
      for (int i = i0; i <= i1; ++i) total += c_at(i);
      double measured;
      const auto full = [&](int i) { return c_at(i) > 1 - 1e-6; };
      const auto empty = [&](int i) { return c_at(i) < 1e-6; };
      if (full(i0) && empty(i1))
        measured = i0 - 0.5 + total;
      else if (empty(i0) && full(i1))
        measured = i1 + 0.5 - total;
      else
        continue;  // the other side of the outline is too close (tips)
      const double err = std::abs(measured - edge);
      sum += err;
      worst = std::max(worst, err);
      ++count;
    }
  }
  ASSERT_GT(count, 400);
  EXPECT_LT(sum / count, 2e-3) << "mean |error| px over " << count << " crossings";
  EXPECT_LT(worst, 5e-3);
}

TEST(Spheres, FastClassificationMatchesBruteForceSampling) {
  // Brute force: every sub-sample undistorted exactly by the camera model and
  // tested against the cone. With supersample 1 the renderer integrates one
  // line per pixel exactly; brute force approximates the same pixel area, so
  // the two agree to the brute-force sampling error, and no pixel is
  // misclassified as wholly in or out.
  SceneSpec s;
  s.camera = paper_camera();
  s.spheres = {{{100, 70, 280}, 14}};  // lower right, well inside the frame
  std::vector<SphereTruth> truth;
  const cv::Mat cov = coverage(render_spheres_float(s, &truth), s.background, s.foreground);
  const cv::Rect box = truth[0].bbox;
  const cv::Vec3d X = s.spheres[0].center_mm;
  const double sq = X.dot(X) - 14.0 * 14.0;
  const int N = 8;
  double worst = 0;
  // Every 3rd row keeps the brute force cheap (sub-samples x pixels x Newton).
  for (int y = box.y - 1; y < box.y + box.height + 1; y += 3)
    for (int x = box.x - 1; x < box.x + box.width + 1; ++x) {
      int in = 0;
      for (int i = 0; i < N; ++i)
        for (int j = 0; j < N; ++j) {
          const cv::Point2d n = s.camera.undistort_to_normalized({x - 0.5 + (j + 0.5) / N, y - 0.5 + (i + 0.5) / N});
          const cv::Vec3d r(n.x, n.y, 1);
          const double rX = r.dot(X);
          if (rX > 0 && rX * rX >= r.dot(r) * sq) ++in;
        }
      const double brute = static_cast<double>(in) / (N * N);
      worst = std::max(worst, std::abs(brute - cov.at<double>(y, x)));
    }
  // An 8 x 8 grid resolves coverage to about +-1/16 near a straight edge.
  EXPECT_LT(worst, 0.07);
}

TEST(Spheres, BacklitIsTheInverseOfBright) {
  SceneSpec s = small_scene();
  s.blur_sigma_px = 0.8;
  s.spheres = {{{30, 20, 300}, 14}, {{-25, -10, 260}, 12}};
  const cv::Mat bright = render_spheres_float(s);
  s.look = Look::backlit;
  const cv::Mat backlit = render_spheres_float(s);
  cv::Mat sum = bright + backlit;
  EXPECT_LT(max_abs_diff(sum, cv::Mat(sum.size(), CV_32F, cv::Scalar(s.background + s.foreground))), 1e-3);
  EXPECT_FLOAT_EQ(backlit.at<float>(0, 0), static_cast<float>(s.foreground));
}

TEST(Spheres, LambertContrastFallsTowardTheLimbButKeepsAStep) {
  SceneSpec s = small_scene();
  s.look = Look::lambert;
  const cv::Vec3d X(0, 0, 300);
  const double R = 14;
  s.spheres = {{X, R}};
  std::vector<SphereTruth> truth;
  const cv::Mat img = render_spheres_float(s, &truth);
  const double bg = s.background, fg = s.foreground, amb = s.lambert_ambient;
  const int cy = 300 - 1, cxp = 400 - 1;  // pixel next to the (399.5, 299.5) principal point
  EXPECT_NEAR(img.at<float>(cy, cxp), fg, 0.05);
  // Analytic shading at an interior pixel centre: cos(gamma) = sqrt(F) / (R |x|).
  const double b = truth[0].ellipse_undistorted.b;
  const int xin = cxp + static_cast<int>(0.8 * b);
  const cv::Vec3d ray((xin - s.camera.cx) / s.camera.fx, (cy - s.camera.cy) / s.camera.fy, 1);
  const double F = std::pow(ray.dot(X), 2) - ray.dot(ray) * (X.dot(X) - R * R);
  const double expect = bg + (fg - bg) * (amb + (1 - amb) * std::sqrt(F) / (R * cv::norm(ray)));
  EXPECT_NEAR(img.at<float>(cy, xin), expect, 0.05);
  // Near the limb: well below the centre, still well above the background.
  const int xlimb = static_cast<int>(std::floor(s.camera.cx + b)) - 1;  // last pixel fully inside
  const float limb = img.at<float>(cy, xlimb);
  EXPECT_LT(limb, bg + (fg - bg) * (amb + (1 - amb) * 0.3));
  EXPECT_GT(limb, bg + (fg - bg) * amb);
  EXPECT_NEAR(img.at<float>(cy, xlimb + 3), bg, 1e-4);
}

TEST(Spheres, LambertPixelsAreTheMeanOfTheShadingOverThePixel) {
  // Brute force: 64 x 64 point samples per pixel, each shaded from its own
  // ray, along a row that runs from the disc centre out through the limb.
  SceneSpec s = small_scene();
  s.look = Look::lambert;
  const cv::Vec3d X(20, 10, 300);
  const double R = 14, sq = X.dot(X) - R * R, amb = s.lambert_ambient;
  s.spheres = {{X, R}};
  std::vector<SphereTruth> truth;
  const cv::Mat img = render_spheres_float(s, &truth);
  const Ellipse& e = truth[0].ellipse_undistorted;
  const int y = static_cast<int>(std::lround(e.cy)) + 7;
  const int N = 64;
  double worst = 0;
  for (int x = static_cast<int>(e.cx + e.a) - 12; x <= static_cast<int>(e.cx + e.a) + 2; ++x) {
    double sum = 0;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) {
        const cv::Vec3d r((x - 0.5 + (j + 0.5) / N - s.camera.cx) / s.camera.fx,
                          (y - 0.5 + (i + 0.5) / N - s.camera.cy) / s.camera.fy, 1);
        const double F = std::pow(r.dot(X), 2) - r.dot(r) * sq;
        if (F >= 0) sum += amb + (1 - amb) * std::sqrt(F) / (R * cv::norm(r));
      }
    const double expect = s.background + (s.foreground - s.background) * sum / (N * N);
    worst = std::max(worst, std::abs(static_cast<double>(img.at<float>(y, x)) - expect));
  }
  EXPECT_LT(worst, 0.05);  // grey levels (centre-sampling the first interior pixels would give ~0.08)
}

TEST(Spheres, NearerSphereWins) {
  SceneSpec s = small_scene();
  s.look = Look::lambert;
  // The near sphere's centre ray grazes the far sphere off its centre, where
  // the far sphere alone would be darker than the full foreground.
  s.spheres = {{{8, 0, 400}, 14}, {{0, 0, 250}, 10}};
  const cv::Mat img = render_spheres_float(s);
  EXPECT_NEAR(img.at<float>(299, 399), s.foreground, 0.1);
  SceneSpec far_only = s;
  far_only.spheres = {s.spheres[0]};
  EXPECT_LT(render_spheres_float(far_only).at<float>(299, 399), s.foreground - 5);
}

TEST(Spheres, PsfEqualsFullFrameGaussianBlur) {
  SceneSpec s = small_scene();
  s.spheres = {{{30, 20, 300}, 14}, {{-25, -10, 260}, 12}};
  const cv::Mat sharp = render_spheres_float(s);
  s.blur_sigma_px = 1.3;
  std::vector<SphereTruth> truth;
  const cv::Mat blurred = render_spheres_float(s, &truth);
  const int h = static_cast<int>(std::ceil(4 * s.blur_sigma_px));
  cv::Mat reference;
  cv::GaussianBlur(sharp, reference, cv::Size(2 * h + 1, 2 * h + 1), s.blur_sigma_px, s.blur_sigma_px,
                   cv::BORDER_REPLICATE);
  EXPECT_LT(max_abs_diff(blurred, reference), 1e-3);
  EXPECT_GT(max_abs_diff(blurred, sharp), 10);  // it did blur
  // Blur keeps the total intensity above background.
  EXPECT_NEAR(cv::sum(blurred - s.background)[0], cv::sum(sharp - s.background)[0],
              1e-5 * cv::sum(sharp - s.background)[0]);
}

TEST(Noise, GaussianHasTheRequestedSigma) {
  SceneSpec s = small_scene();
  s.background = 100;
  s.noise.gaussian_sigma = 4.0;
  s.noise.seed = 7;
  const cv::Mat img = render_spheres_float(s);
  cv::Scalar mean, sd;
  cv::meanStdDev(img, mean, sd);
  EXPECT_NEAR(mean[0], 100.0, 0.02);
  EXPECT_NEAR(sd[0], 4.0, 0.02);  // 480000 samples: relative sd error ~0.1 %
  // Gaussian shape, tails included: P(|z| > k) for k = 1, 2, 3, 4 within 5
  // binomial standard deviations, and the kurtosis.
  const double n = static_cast<double>(img.total());
  for (const auto& [k, p] : {std::pair{1.0, 0.3173105}, {2.0, 0.0455003}, {3.0, 0.0026998}, {4.0, 0.0000633}}) {
    const double beyond = cv::countNonZero(cv::abs(img - 100.0) > 4.0 * k);
    EXPECT_NEAR(beyond, p * n, 5 * std::sqrt(n * p * (1 - p)) + 1) << "k = " << k;
  }
  cv::Mat z = (img - 100.0) / 4.0, z2 = z.mul(z);
  EXPECT_NEAR(cv::mean(z2.mul(z2))[0], 3.0, 0.05);
  EXPECT_NEAR(cv::mean(z2.mul(z))[0], 0.0, 0.02);  // skewness
}

TEST(Noise, SaltAndPepperHasTheRequestedDensity) {
  SceneSpec s = small_scene();
  s.background = 100;
  s.noise.salt_pepper_density = 0.05;
  s.noise.seed = 11;
  const cv::Mat img = render_spheres(s).image;
  const double n = static_cast<double>(img.total());
  const double salt = cv::countNonZero(img == 255), pepper = cv::countNonZero(img == 0);
  const double sd = std::sqrt(n * 0.05 * 0.95);
  EXPECT_NEAR(salt + pepper, 0.05 * n, 5 * sd);
  EXPECT_NEAR(salt, pepper, 5 * std::sqrt(n * 0.05));
  EXPECT_EQ(cv::countNonZero(img == 100), static_cast<int>(n - salt - pepper));  // everything else untouched
  s.noise.salt_pepper_density = 1.0;
  const cv::Mat all = render_spheres(s).image;
  EXPECT_EQ(cv::countNonZero(all == 255) + cv::countNonZero(all == 0), static_cast<int>(n));
}

TEST(Noise, SameSeedSameImageDifferentSeedDifferentNoise) {
  SceneSpec s = small_scene();
  s.spheres = {{{30, 20, 300}, 14}};
  s.blur_sigma_px = 0.7;
  s.noise = {2.0, 0.01, 42};
  const cv::Mat a = render_spheres(s).image, b = render_spheres(s).image;
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
  s.noise.seed = 43;
  const cv::Mat c = render_spheres(s).image;
  EXPECT_GT(cv::countNonZero(a != c), static_cast<int>(a.total() / 2));
  // The 8-bit frame is the float frame rounded and saturated.
  s.noise.seed = 42;
  cv::Mat f8;
  render_spheres_float(s).convertTo(f8, CV_8U);
  EXPECT_EQ(cv::norm(a, f8, cv::NORM_INF), 0);
  EllipseImageSpec e;
  e.ellipse = {70, 70, 40, 30, 10};
  e.noise = {3.0, 0.02, 5};
  EXPECT_EQ(cv::norm(render_ellipse_image(e), render_ellipse_image(e), cv::NORM_INF), 0);
  EllipseImageSpec e2 = e;
  e2.noise.seed = 6;
  EXPECT_GT(cv::norm(render_ellipse_image(e), render_ellipse_image(e2), cv::NORM_INF), 0);
}

TEST(Spheres, VisibilityAndBoundingBox) {
  SceneSpec s = small_scene();
  s.blur_sigma_px = 1.0;
  // Centred; cut by the left border; just inside by less than the 3 sigma margin; behind the image plane.
  const double f = s.camera.fx;
  const double z = 300, b = f * 14 / std::sqrt(z * z - 14 * 14);
  const double x_margin = (0 - 0.5 + b + 1.5 - s.camera.cx) * z / f;  // 1.5 px < 3 sigma from the border
  s.spheres = {{{0, 0, z}, 14}, {{-60, 0, z}, 14}, {{x_margin, 0, z}, 14}, {{0, 0, 10}, 14}};
  const RenderedFrame fr = render_spheres(s);
  ASSERT_EQ(fr.truth.size(), 4u);
  EXPECT_TRUE(fr.truth[0].fully_visible);
  EXPECT_FALSE(fr.truth[1].fully_visible);
  EXPECT_FALSE(fr.truth[2].fully_visible);
  EXPECT_FALSE(fr.truth[3].fully_visible);
  EXPECT_FALSE(fr.truth[3].imaged);
  EXPECT_TRUE(fr.truth[3].bbox.empty());
  const cv::Rect frame(0, 0, s.size.width, s.size.height);
  for (int i = 0; i < 3; ++i)
    EXPECT_EQ(fr.truth[static_cast<std::size_t>(i)].bbox & frame, fr.truth[static_cast<std::size_t>(i)].bbox);
  EXPECT_EQ(fr.truth[1].bbox.x, 0);
  // The centred box is the silhouette's pixel extent: 2 b wide (plus edge pixels).
  EXPECT_NEAR(fr.truth[0].bbox.width, 2 * b, 2.0);
  EXPECT_NEAR(fr.truth[0].bbox.height, 2 * b, 2.0);
}

TEST(Renderer, RejectsMalformedSpecs) {
  SceneSpec s = small_scene();
  s.supersample = 0;
  EXPECT_THROW(render_spheres(s), std::invalid_argument);
  s = small_scene();
  s.spheres = {{{0, 0, 300}, -1}};
  EXPECT_THROW(render_spheres(s), std::invalid_argument);
  s = small_scene();
  s.size = {640, 480};  // camera says 800 x 600
  EXPECT_THROW(render_spheres(s), std::invalid_argument);
  s = small_scene();
  s.noise.salt_pepper_density = 1.5;
  EXPECT_THROW(render_spheres(s), std::invalid_argument);
  EllipseImageSpec e;
  e.ellipse = {70, 70, 30, 20, 0};
  e.blur_ksize = 4;
  EXPECT_THROW(render_ellipse_image(e), std::invalid_argument);
}

}  // namespace

// The envelope nuisances (NuisanceSpec): each one does what it says, and none
// touches a frame while at its default.
TEST(Nuisances, DefaultsLeaveTheFrameUntouchedAndEachActsWhereItShould) {
  SceneSpec s = small_scene();
  s.spheres = {{{0, 0, 300}, 14}};
  s.blur_sigma_px = 1;
  s.background = 40;
  s.foreground = 200;
  const cv::Mat plain = render_spheres_float(s);
  SceneSpec same = s;
  same.nuisance.highlight_radius = 0.3;  // inert while highlight_level is 0
  same.nuisance.dust_level = 0;          // inert while dust_radius_px is 0
  EXPECT_EQ(cv::norm(render_spheres_float(same), plain, cv::NORM_INF), 0.0);

  std::vector<SphereTruth> truth;
  render_spheres_float(s, &truth);
  const double rho = truth[0].ellipse_undistorted.a;
  const cv::Point2d c = truth[0].projected_center_distorted_px;

  SceneSpec hl = s;
  hl.nuisance.highlight_level = 255;
  const RenderedFrame h = render_spheres(hl);
  const cv::Point spot(cvRound(c.x + hl.nuisance.highlight_offset.x * rho),
                       cvRound(c.y + hl.nuisance.highlight_offset.y * rho));
  EXPECT_EQ(h.image.at<std::uint8_t>(spot), 255) << "the highlight saturates";
  const cv::Point rim(cvRound(c.x + rho + 3), cvRound(c.y));
  EXPECT_EQ(h.image.at<std::uint8_t>(rim), render_spheres(s).image.at<std::uint8_t>(rim)) << "and stays inside";

  SceneSpec vg = s;
  vg.nuisance.vignetting_corner = 0.35;
  const cv::Mat v = render_spheres_float(vg);
  EXPECT_NEAR(v.at<float>(0, 0), 40 * (0.35 + 0.65 * (1 - (400.0 * 400 + 300.0 * 300) / (400.0 * 400 + 300.0 * 300))),
              0.5);
  EXPECT_NEAR(v.at<float>(300, 0), 40 * (1 - 0.65 * 400.0 * 400 / (400.0 * 400 + 300.0 * 300)), 0.01)
      << "quadratic in the distance from the centre";

  SceneSpec gr = s;
  gr.nuisance.gradient_x = 0.4;
  const cv::Mat g = render_spheres_float(gr);
  EXPECT_NEAR(g.at<float>(10, 0), 40 * 0.8, 0.01);
  EXPECT_NEAR(g.at<float>(10, 799), 40 * (1 + 0.4 * (799.0 / 800 - 0.5)), 0.01);

  SceneSpec du = s;
  du.nuisance.dust_radius_px = 3;
  du.nuisance.dust_level = 40;
  du.nuisance.dust_angle_deg = 0;
  const cv::Mat d = render_spheres_float(du);
  cv::Mat diff;
  cv::absdiff(d, plain, diff);
  cv::Point where;
  double most = 0;
  cv::minMaxLoc(diff, nullptr, &most, nullptr, &where);
  EXPECT_GT(most, 50) << "the speck darkens the rim";
  EXPECT_NEAR(where.x, c.x + rho, 4);
  EXPECT_NEAR(where.y, c.y, 4);
}

// Occluders: exact area coverage at their grey level, in front of the spheres.
TEST(Renderer, OccluderCoversPixelsByArea) {
  sphered::sim::SceneSpec s;
  s.camera = sphered::sim::paper_camera();
  s.size = *s.camera.image_size;
  s.background = 20;
  s.foreground = 200;
  s.spheres.push_back({{0, 0, 300}, 14});  // image radius ~107 px at the principal point
  const cv::Point2d c(1344.87, 1010.973);
  // A rectangle whose left edge is at x = c.x + 0.25 (+ 0.5 px into pixel 1345's square), over the sphere's right half.
  s.occluders.push_back({{{1345.25, c.y - 300}, {1700, c.y - 300}, {1700, c.y + 300}, {1345.25, c.y + 300}}, 100});
  const cv::Mat img = sphered::sim::render_spheres_float(s);
  const int y = 1011;
  EXPECT_NEAR(img.at<float>(y, 1345), 200 * 0.75 + 100 * 0.25, 1e-3);  // pixel 1345 spans [1344.5, 1345.5]
  EXPECT_NEAR(img.at<float>(y, 1346), 100, 1e-4);
  EXPECT_NEAR(img.at<float>(y, 1650), 100, 1e-4) << "over the background too";
  EXPECT_NEAR(img.at<float>(y, 1300), 200, 1e-4) << "the sphere left of it is untouched";
  EXPECT_NEAR(img.at<float>(y, 1800), 20, 1e-4);
  sphered::sim::SceneSpec plain = s;
  plain.occluders.clear();
  const cv::Mat ref = sphered::sim::render_spheres_float(plain);
  EXPECT_EQ(cv::countNonZero(ref(cv::Rect(0, 0, 1344, s.size.height)) != img(cv::Rect(0, 0, 1344, s.size.height))), 0);
}
