// Camera model: distortion / undistortion round trips over the whole frame of
// the paper's camera, including the corners where cv::undistortPoints' default
// iteration count is not enough.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "sphered/camera_model.hpp"
#include "sim/renderer.hpp"

namespace sphered {
namespace {

constexpr int kW = 2592, kH = 1944;

using sim::paper_camera;  // the paper's calibration, 2592x1944 (kW x kH)

// Distorted pixels covering the frame: a 16 px grid, the border rows and
// columns, and the exact corners (also half a pixel outside them).
std::vector<cv::Point2d> frame_points() {
  std::vector<cv::Point2d> pts;
  for (int y = 0; y < kH; y += 16)
    for (int x = 0; x < kW; x += 16) pts.push_back({x + 0.37, y + 0.61});
  for (int x = 0; x < kW; x += 7) {
    pts.push_back({static_cast<double>(x), 0.0});
    pts.push_back({static_cast<double>(x), kH - 1.0});
  }
  for (int y = 0; y < kH; y += 7) {
    pts.push_back({0.0, static_cast<double>(y)});
    pts.push_back({kW - 1.0, static_cast<double>(y)});
  }
  for (const cv::Point2d c : {cv::Point2d(0, 0), cv::Point2d(kW - 1, 0), cv::Point2d(0, kH - 1),
                              cv::Point2d(kW - 1, kH - 1), cv::Point2d(-0.5, -0.5), cv::Point2d(kW - 0.5, kH - 0.5)})
    pts.push_back(c);
  return pts;
}

const std::vector<cv::Point2d> kCorners = {{0, 0}, {kW - 1, 0}, {0, kH - 1}, {kW - 1, kH - 1}};

TEST(CameraModel, UndistortRoundTripOverTheWholeFrame) {
  const CameraModel cam = paper_camera();
  ASSERT_TRUE(cam.has_distortion());
  double worst = 0;
  cv::Point2d worst_at;
  for (const cv::Point2d& p : frame_points()) {
    const cv::Point2d xn = cam.undistort_to_normalized(p);
    const double err = cv::norm(cam.distort_normalized(xn) - p);
    if (err > worst) {
      worst = err;
      worst_at = p;
    }
    // undistort_pixel is the same point expressed with K.
    const cv::Point2d up = cam.undistort_pixel(p);
    EXPECT_NEAR(up.x, cam.fx * xn.x + cam.cx, 1e-9);
    EXPECT_NEAR(up.y, cam.fy * xn.y + cam.cy, 1e-9);
  }
  std::printf("distort(undistort(p)) - p over the frame: max %.3e px (at %.1f, %.1f)\n", worst, worst_at.x, worst_at.y);
  EXPECT_LT(worst, 1e-9);
}

TEST(CameraModel, DistortThenUndistortRecoversTheIdealPoint) {
  const CameraModel cam = paper_camera();
  double worst = 0;
  // Ideal (undistorted) points whose images fill the frame and reach past the corners.
  for (double yn = -0.50; yn <= 0.50; yn += 0.01)
    for (double xn = -0.64; xn <= 0.64; xn += 0.01) {
      const cv::Point2d d = cam.distort_normalized({xn, yn});
      const cv::Point2d back = cam.undistort_to_normalized(d);
      // Compare in pixels.
      worst = std::max(worst, std::hypot(cam.fx * (back.x - xn), cam.fy * (back.y - yn)));
    }
  EXPECT_LT(worst, 1e-9);
}

TEST(CameraModel, OpenCvDefaultCriteriaAreWorseAtTheCorners) {
  const CameraModel cam = paper_camera();
  const cv::Mat K(cam.K());
  const cv::Mat D(1, 5, CV_64F, const_cast<double*>(cam.dist.data()));
  double ours = 0, opencv = 0;
  for (const cv::Point2d& c : kCorners) {
    std::vector<cv::Point2d> in{c}, out;
    cv::undistortPoints(in, out, K, D);  // default: 5 fixed-point iterations
    opencv = std::max(opencv, cv::norm(cam.distort_normalized(out[0]) - c));
    ours = std::max(ours, cv::norm(cam.distort_normalized(cam.undistort_to_normalized(c)) - c));
  }
  std::printf("corner reprojection error: cv::undistortPoints (default criteria) %.3e px, ours %.3e px\n", opencv,
              ours);
  EXPECT_LT(ours, 1e-6);
  EXPECT_LT(ours, 1e-9);
  EXPECT_GT(opencv, ours);
  EXPECT_GT(opencv, 1e-6);  // the reason we do not rely on it
}

TEST(CameraModel, BatchEqualsSinglePoint) {
  const CameraModel cam = paper_camera();
  const std::vector<cv::Point2d> pts = frame_points();
  std::vector<cv::Point2d> out;
  cam.undistort_pixels(pts, out);
  ASSERT_EQ(out.size(), pts.size());
  double worst = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) worst = std::max(worst, cv::norm(out[i] - cam.undistort_pixel(pts[i])));
  EXPECT_LT(worst, 1e-9);
  cam.undistort_pixels({}, out);
  EXPECT_TRUE(out.empty());
}

TEST(CameraModel, NoDistortionIsThePinhole) {
  CameraModel cam = paper_camera();
  cam.dist = {};
  EXPECT_FALSE(cam.has_distortion());
  const cv::Point2d p{2000.25, 17.5};
  EXPECT_EQ(cam.undistort_pixel(p), p);
  std::vector<cv::Point2d> out;
  cam.undistort_pixels(std::vector<cv::Point2d>{p}, out);
  EXPECT_EQ(out[0], p);
  const cv::Vec3d X{30, -40, 300};
  const cv::Point2d q = cam.project(X);
  EXPECT_NEAR(q.x, cam.fx * 0.1 + cam.cx, 1e-12);
  EXPECT_NEAR(q.y, cam.fy * (-40.0 / 300) + cam.cy, 1e-12);
  // project = distort_normalized of X / Z with distortion too.
  const CameraModel d = paper_camera();
  const cv::Point2d r = d.project(X), s = d.distort_normalized({X[0] / X[2], X[1] / X[2]});
  EXPECT_EQ(r, s);
}

}  // namespace
}  // namespace sphered
