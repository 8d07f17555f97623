#pragma once
// Pinhole camera with OpenCV's 5-term distortion (k1, k2, p1, p2, k3).
// Pixel convention (OpenCV): the centre of the top-left pixel is (0, 0).
// "Undistorted pixel" = the ideal pinhole image point expressed with the same K.
// Immutable after construction; safe to share between threads.
#include <array>
#include <optional>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

namespace sphered {

struct CameraModel {
  double fx = 1, fy = 1, cx = 0, cy = 0;
  std::array<double, 5> dist{};        // k1, k2, p1, p2, k3 (OpenCV order)
  std::optional<cv::Size> image_size;  // when set, frames of another size are errors

  cv::Matx33d K() const { return {fx, 0, cx, 0, fy, cy, 0, 0, 1}; }
  bool has_distortion() const;

  // Normalised image coords (x/z, y/z) -> distorted pixel. Exact, cheap.
  cv::Point2d distort_normalized(cv::Point2d xn) const;
  // Camera-frame point (mm) -> distorted pixel.
  cv::Point2d project(const cv::Vec3d& X) const;
  // Distorted pixel -> normalised coords; iterates to |reprojection| < 1e-9 px
  // (cv::undistortPoints' default 5 iterations are not enough near the corners).
  cv::Point2d undistort_to_normalized(cv::Point2d distorted_px) const;
  // Distorted pixel -> undistorted pixel (same K).
  cv::Point2d undistort_pixel(cv::Point2d distorted_px) const;
  // Batch version of undistort_pixel (hot path: all edge points of a sphere).
  void undistort_pixels(std::span<const cv::Point2d> in, std::vector<cv::Point2d>& out) const;
  // Undistorted pixel <-> normalised.
  cv::Point2d normalized_from_pixel(cv::Point2d undist_px) const {
    return {(undist_px.x - cx) / fx, (undist_px.y - cy) / fy};
  }
  cv::Point2d pixel_from_normalized(cv::Point2d xn) const { return {fx * xn.x + cx, fy * xn.y + cy}; }
};

}  // namespace sphered
