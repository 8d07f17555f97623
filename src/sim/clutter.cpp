#include "sim/clutter.hpp"

#include <algorithm>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace sphered::sim {

cv::Mat hall_backdrop(cv::Size size, int floor_y, std::uint64_t seed) {
  floor_y = std::clamp(floor_y, 0, size.height);
  cv::Mat b(size, CV_8UC1, cv::Scalar(40));
  cv::RNG rng(seed);
  for (int y = 0; y < floor_y; y += 24)
    for (int x = -((y / 24) % 2) * 30; x < size.width; x += 60)
      cv::rectangle(b, cv::Rect(x + 2, y + 2, 56, 20), cv::Scalar(rng.uniform(45, 95)), cv::FILLED);
  cv::rectangle(b, cv::Rect(0, floor_y, size.width, size.height - floor_y), cv::Scalar(185), cv::FILLED);
  for (int x = 0; x < size.width; x += 80) cv::line(b, {x, floor_y}, {x - 200, size.height}, cv::Scalar(160), 2);
  cv::Mat f;
  cv::GaussianBlur(b, f, cv::Size(0, 0), 1.0);
  return f;
}

void add_support(SceneSpec& scene, cv::Point2d c, double r, double level) {
  // One occluder layer a scene: a second one would need a compositing rule
  // nobody has asked for yet.
  if (!scene.backdrop.occluder_alpha.empty())
    throw std::invalid_argument("add_support: the scene already has an occluder layer");
  cv::Mat alpha(scene.size, CV_32F, cv::Scalar(0));
  cv::ellipse(alpha, cv::Point(cvRound(c.x), cvRound(c.y + 0.92 * r)),
              cv::Size(std::max(1, cvRound(0.7 * r)), std::max(1, cvRound(0.12 * r))), 0, 0, 360, cv::Scalar(1),
              cv::FILLED);
  const int post = std::max(4, cvRound(0.075 * r));  // half width
  cv::rectangle(alpha, cv::Rect(cvRound(c.x) - post, cvRound(c.y + r), 2 * post, cvRound(4 * r)), cv::Scalar(1),
                cv::FILLED);
  cv::GaussianBlur(alpha, alpha, cv::Size(0, 0), 1.0);
  scene.backdrop.occluder_alpha = alpha;
  scene.backdrop.occluder_image = cv::Mat(scene.size, CV_32FC1, cv::Scalar(level));
}

}  // namespace sphered::sim
