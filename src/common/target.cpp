#include "sphered/target.hpp"

#include <algorithm>

namespace sphered {

std::array<double, 4> TargetPose::quaternion() const {
  // Shepperd's method: pick the largest of w, x, y, z to divide by, so the
  // result stays exact for rotations near 180 degrees.
  const cv::Matx33d& R = rotation;
  const double tr = R(0, 0) + R(1, 1) + R(2, 2);
  double w, x, y, z;
  if (tr >= R(0, 0) && tr >= R(1, 1) && tr >= R(2, 2)) {
    const double s = 2 * std::sqrt(std::max(0.0, 1 + tr));
    w = s / 4, x = (R(2, 1) - R(1, 2)) / s, y = (R(0, 2) - R(2, 0)) / s, z = (R(1, 0) - R(0, 1)) / s;
  } else if (R(0, 0) >= R(1, 1) && R(0, 0) >= R(2, 2)) {
    const double s = 2 * std::sqrt(std::max(0.0, 1 + R(0, 0) - R(1, 1) - R(2, 2)));
    w = (R(2, 1) - R(1, 2)) / s, x = s / 4, y = (R(0, 1) + R(1, 0)) / s, z = (R(0, 2) + R(2, 0)) / s;
  } else if (R(1, 1) >= R(2, 2)) {
    const double s = 2 * std::sqrt(std::max(0.0, 1 + R(1, 1) - R(0, 0) - R(2, 2)));
    w = (R(0, 2) - R(2, 0)) / s, x = (R(0, 1) + R(1, 0)) / s, y = s / 4, z = (R(1, 2) + R(2, 1)) / s;
  } else {
    const double s = 2 * std::sqrt(std::max(0.0, 1 + R(2, 2) - R(0, 0) - R(1, 1)));
    w = (R(1, 0) - R(0, 1)) / s, x = (R(0, 2) + R(2, 0)) / s, y = (R(1, 2) + R(2, 1)) / s, z = s / 4;
  }
  const double n = std::sqrt(w * w + x * x + y * y + z * z);
  const double sgn = w < 0 ? -1.0 : 1.0;
  return {sgn * w / n, sgn * x / n, sgn * y / n, sgn * z / n};
}

std::array<double, 3> TargetPose::euler_zyx_deg() const {
  const cv::Matx33d& R = rotation;
  constexpr double deg = 180.0 / CV_PI;
  // R = Rz(a) Ry(b) Rx(c): R(2,0) = -sin b; at the gimbal lock (|b| = 90 deg)
  // only a - c (or a + c) is defined and c is set to 0.
  const double sb = std::clamp(-R(2, 0), -1.0, 1.0);
  const double b = std::asin(sb);
  double a, c;
  if (std::abs(sb) < 1 - 1e-12) {
    a = std::atan2(R(1, 0), R(0, 0));
    c = std::atan2(R(2, 1), R(2, 2));
  } else {
    a = std::atan2(-R(0, 1), R(1, 1));
    c = 0;
  }
  return {a * deg, b * deg, c * deg};
}

cv::Vec3d TargetPose::sigma_translation_mm() const {
  return {std::sqrt(std::max(0.0, covariance(3, 3))), std::sqrt(std::max(0.0, covariance(4, 4))),
          std::sqrt(std::max(0.0, covariance(5, 5)))};
}

cv::Vec3d TargetPose::sigma_rotation_deg() const {
  constexpr double deg = 180.0 / CV_PI;
  return {deg * std::sqrt(std::max(0.0, covariance(0, 0))), deg * std::sqrt(std::max(0.0, covariance(1, 1))),
          deg * std::sqrt(std::max(0.0, covariance(2, 2)))};
}

}  // namespace sphered
