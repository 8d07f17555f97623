#include "sim/target_scene.hpp"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sphered::sim {

std::vector<SphereSpec> place_target(const std::vector<cv::Vec3d>& geometry_mm, const cv::Matx33d& R,
                                     const cv::Vec3d& t_mm, double radius_mm) {
  std::vector<SphereSpec> out;
  out.reserve(geometry_mm.size());
  for (const auto& p : geometry_mm) out.push_back({R * p + t_mm, radius_mm});
  return out;
}

cv::Matx33d view_rotation(double about_view_deg, double tilt_x_deg, double tilt_y_deg) {
  const double a = about_view_deg * CV_PI / 180, b = tilt_x_deg * CV_PI / 180, c = tilt_y_deg * CV_PI / 180;
  const cv::Matx33d Rz(std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1);
  const cv::Matx33d Rx(1, 0, 0, 0, std::cos(b), -std::sin(b), 0, std::sin(b), std::cos(b));
  const cv::Matx33d Ry(std::cos(c), 0, std::sin(c), 0, 1, 0, -std::sin(c), 0, std::cos(c));
  return Rz * Rx * Ry;
}

void add_reflection(SceneSpec& scene, cv::Point2d center_px, double a_px, double b_px, double angle_deg, double level) {
  if (scene.backdrop.image.empty())
    scene.backdrop.image = cv::Mat(scene.size, CV_32FC1, cv::Scalar(scene.background));
  else if (scene.backdrop.image.type() != CV_32FC1)
    scene.backdrop.image.convertTo(scene.backdrop.image, CV_32FC1);
  // Drawn 8x supersampled by cv::ellipse's fixed-point shift, then smoothed a
  // little: a soft-edged smear, as a reflection on a shiny part looks.
  constexpr int shift = 3;
  const cv::Point c(static_cast<int>(std::lround(center_px.x * (1 << shift))),
                    static_cast<int>(std::lround(center_px.y * (1 << shift))));
  const cv::Size ax(static_cast<int>(std::lround(a_px * (1 << shift))),
                    static_cast<int>(std::lround(b_px * (1 << shift))));
  cv::Mat mask(scene.size, CV_32FC1, cv::Scalar(0));
  cv::ellipse(mask, c, ax, angle_deg, 0, 360, cv::Scalar(1.0), cv::FILLED, cv::LINE_AA, shift);
  cv::GaussianBlur(mask, mask, cv::Size(0, 0), 1.5);
  cv::Mat& img = scene.backdrop.image;
  img = img.mul(1 - mask) + mask * level;
}

}  // namespace sphered::sim
