#include "gradmax.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "measure/conic_fit.hpp"
#include "measure/sphere.hpp"

namespace sphered::tools {

namespace {

double bilinear(const cv::Mat& g, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= g.cols || y0 + 1 >= g.rows) return std::numeric_limits<double>::quiet_NaN();
  const double fx = x - x0, fy = y - y0;
  const auto at = [&](int r, int c) { return static_cast<double>(g.at<std::uint8_t>(r, c)); };
  return (1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1)) +
         fy * ((1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1));
}

}  // namespace

std::vector<cv::Vec3d> gradient_maximum_spheres(const cv::Mat& gray, const CameraModel& cam, double radius_mm) {
  std::vector<cv::Vec3d> out;
  cv::Mat bin;
  cv::threshold(gray, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  const bool dark_object = cv::countNonZero(bin) * 2 > static_cast<int>(bin.total());
  if (dark_object) cv::bitwise_not(bin, bin);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<cv::Point2d> edge, undist;
  for (const auto& c : contours) {
    if (c.size() < 30) continue;
    const cv::RotatedRect r = cv::fitEllipse(c);
    const double a = 0.5 * static_cast<double>(r.size.width), b = 0.5 * static_cast<double>(r.size.height);
    const double rcx = static_cast<double>(r.center.x), rcy = static_cast<double>(r.center.y);
    if (std::min(a, b) < 6) continue;
    const double th = static_cast<double>(r.angle) * std::numbers::pi / 180.0;
    const double cs = std::cos(th), sn = std::sin(th);
    const int n = std::max(64, static_cast<int>(2 * std::numbers::pi * std::max(a, b)));
    const double reach = 8.0, ds = 0.25;
    const int m = static_cast<int>(2 * reach / ds) + 1;
    std::vector<double> prof(static_cast<std::size_t>(m));
    edge.clear();
    for (int i = 0; i < n; ++i) {
      const double t = 2 * std::numbers::pi * i / n;
      const double ex = a * std::cos(t), ey = b * std::sin(t);
      const cv::Point2d p(rcx + ex * cs - ey * sn, rcy + ex * sn + ey * cs);
      // Outward normal of the ellipse at p: gradient of (x/a)^2 + (y/b)^2.
      double nx = ex / (a * a), ny = ey / (b * b);
      const double nn = std::hypot(nx, ny);
      nx /= nn, ny /= nn;
      const cv::Point2d nrm(nx * cs - ny * sn, nx * sn + ny * cs);
      bool ok = true;
      for (int k = 0; k < m && ok; ++k) {
        const double s = -reach + k * ds;
        prof[static_cast<std::size_t>(k)] = bilinear(gray, p.x + s * nrm.x, p.y + s * nrm.y);
        ok = std::isfinite(prof[static_cast<std::size_t>(k)]);
      }
      if (!ok) continue;
      // Largest fall from inside to outside (bright object) or rise (dark).
      int best = -1;
      double gbest = 0;
      for (int k = 1; k + 1 < m; ++k) {
        double g = (prof[static_cast<std::size_t>(k - 1)] - prof[static_cast<std::size_t>(k + 1)]);
        if (dark_object) g = -g;
        if (g > gbest) gbest = g, best = k;
      }
      if (best < 2 || best > m - 3) continue;
      const auto grad = [&](int k) {
        const double g = prof[static_cast<std::size_t>(k - 1)] - prof[static_cast<std::size_t>(k + 1)];
        return dark_object ? -g : g;
      };
      const double g0 = grad(best - 1), g1 = grad(best), g2 = grad(best + 1);
      const double den = g0 - 2 * g1 + g2;
      const double off = den < 0 ? 0.5 * (g0 - g2) / den : 0.0;
      const double s = -reach + (best + std::clamp(off, -0.5, 0.5)) * ds;
      edge.push_back(p + s * nrm);
    }
    if (edge.size() < 24) continue;
    cam.undistort_pixels(edge, undist);
    const EllipseFit fit = fit_ellipse_robust(undist);
    if (!fit.ok) continue;
    const SphereSolution sol = solve_sphere_cone(fit.conic, cam, radius_mm);
    if (sol.ok) out.push_back(sol.position_mm);
  }
  return out;
}

}  // namespace sphered::tools
