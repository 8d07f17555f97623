#include "sphered/camera_model.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

namespace sphered {

bool CameraModel::has_distortion() const {
  for (double d : dist)
    if (d != 0) return true;
  return false;
}

cv::Point2d CameraModel::distort_normalized(cv::Point2d xn) const {
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double x = xn.x, y = xn.y, r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
  const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
  return {fx * xd + cx, fy * yd + cy};
}

cv::Point2d CameraModel::project(const cv::Vec3d& X) const { return distort_normalized({X[0] / X[2], X[1] / X[2]}); }

namespace {
// Newton's method on distort(x) = target with the analytic Jacobian. From the
// start below it converges quadratically: 2-4 steps to 1e-12 px over the whole
// frame, where cv::undistortPoints' fixed-point iteration needs tens of
// iterations near the corners (its default 5 leave ~1e-3 px there).
// Returns false if it did not reach the tolerance.
bool newton_undistort(const CameraModel& c, cv::Point2d target_px, cv::Point2d& x) {
  const double k1 = c.dist[0], k2 = c.dist[1], p1 = c.dist[2], p2 = c.dist[3], k3 = c.dist[4];
  for (int it = 0; it < 20; ++it) {
    const double r2 = x.x * x.x + x.y * x.y;
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2);  // d radial / d r2
    const double xd = x.x * radial + 2 * p1 * x.x * x.y + p2 * (r2 + 2 * x.x * x.x);
    const double yd = x.y * radial + p1 * (r2 + 2 * x.y * x.y) + 2 * p2 * x.x * x.y;
    const double ex = c.fx * xd + c.cx - target_px.x;
    const double ey = c.fy * yd + c.cy - target_px.y;
    if (ex * ex + ey * ey < 1e-24) return true;  // 1e-12 px
    // Jacobian of (xd, yd) w.r.t. (x, y)
    const double j11 = radial + 2 * x.x * x.x * dradial + 2 * p1 * x.y + 6 * p2 * x.x;
    const double j12 = 2 * x.x * x.y * dradial + 2 * p1 * x.x + 2 * p2 * x.y;
    const double j21 = j12;
    const double j22 = radial + 2 * x.y * x.y * dradial + 6 * p1 * x.y + 2 * p2 * x.x;
    const double a = c.fx * j11, b = c.fx * j12, cc = c.fy * j21, d = c.fy * j22;
    const double det = a * d - b * cc;
    if (!(std::abs(det) > 1e-300)) return false;
    x.x -= (d * ex - b * ey) / det;
    x.y -= (-cc * ex + a * ey) / det;
    if (!std::isfinite(x.x) || !std::isfinite(x.y)) return false;
  }
  return false;
}

// One fixed-point step from the distorted point: x = (xd - tangential) / radial.
cv::Point2d first_guess(const CameraModel& c, cv::Point2d p) {
  const double k1 = c.dist[0], k2 = c.dist[1], p1 = c.dist[2], p2 = c.dist[3], k3 = c.dist[4];
  const double x = (p.x - c.cx) / c.fx, y = (p.y - c.cy) / c.fy;
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double tx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
  const double ty = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
  return {(x - tx) / radial, (y - ty) / radial};
}

cv::Point2d undistort_one(const CameraModel& c, cv::Point2d p) {
  cv::Point2d x = first_guess(c, p);
  if (newton_undistort(c, p, x)) return x;
  // Strong distortion far out: start from OpenCV's fixed-point iteration.
  std::vector<cv::Point2d> in{p}, out;
  cv::undistortPoints(in, out, cv::Mat(c.K()), cv::Mat(1, 5, CV_64F, const_cast<double*>(c.dist.data())), cv::noArray(),
                      cv::noArray(), cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  x = out[0];
  newton_undistort(c, p, x);  // best effort: the closest the model allows
  return x;
}
}  // namespace

cv::Point2d CameraModel::undistort_to_normalized(cv::Point2d p) const {
  if (!has_distortion()) return {(p.x - cx) / fx, (p.y - cy) / fy};
  return undistort_one(*this, p);
}

cv::Point2d CameraModel::undistort_pixel(cv::Point2d p) const {
  return pixel_from_normalized(undistort_to_normalized(p));
}

void CameraModel::undistort_pixels(std::span<const cv::Point2d> in, std::vector<cv::Point2d>& out) const {
  out.resize(in.size());
  if (!has_distortion()) {
    std::copy(in.begin(), in.end(), out.begin());
    return;
  }
  // Edge points come in chains of neighbours: the previous point's solution,
  // moved by the pixel step, starts Newton within ~1e-4 px (2 iterations
  // instead of 4-5 from the fixed-point guess). Same convergence test.
  cv::Point2d prev_in(0, 0), prev_x(0, 0);
  bool have_prev = false;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const cv::Point2d p = in[i];
    cv::Point2d x;
    const double dx = p.x - prev_in.x, dy = p.y - prev_in.y;
    if (have_prev && dx * dx + dy * dy < 16) {
      x = {prev_x.x + dx / fx, prev_x.y + dy / fy};
      if (!newton_undistort(*this, p, x)) x = undistort_one(*this, p);
    } else {
      x = undistort_one(*this, p);
    }
    out[i] = pixel_from_normalized(x);
    prev_in = p;
    prev_x = x;
    have_prev = true;
  }
}

}  // namespace sphered
