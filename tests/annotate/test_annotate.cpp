// The drawing module: what it draws lands where the measurement says.
#include <gtest/gtest.h>

#include "annotate/annotate.hpp"

namespace sphered {
namespace {

int count_colour(const cv::Mat& bgr, cv::Rect r, cv::Vec3b c, int tol = 40) {
  int n = 0;
  r &= cv::Rect(0, 0, bgr.cols, bgr.rows);
  for (int y = r.y; y < r.y + r.height; ++y)
    for (int x = r.x; x < r.x + r.width; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      if (std::abs(p[0] - c[0]) < tol && std::abs(p[1] - c[1]) < tol && std::abs(p[2] - c[2]) < tol) ++n;
    }
  return n;
}

Measurement two_spheres() {
  Measurement m;
  m.status = MeasureStatus::ok;
  SphereResult ok;
  ok.id = 0;
  ok.valid = true;
  ok.ellipse = {200, 240, 40, 40, 0};
  ok.conic = conic_from_ellipse(ok.ellipse);
  ok.center_px = {200, 240};
  ok.position_mm = {1, 2, 300};
  for (int i = 0; i < 90; ++i)
    ok.edge_px.emplace_back(static_cast<float>(200 + 40 * std::cos(i * CV_PI / 45)),
                            static_cast<float>(240 + 40 * std::sin(i * CV_PI / 45)));
  SphereResult bad;
  bad.id = 1;
  bad.valid = false;
  bad.reason = "cut by the image border";
  bad.roi = {560, 200, 80, 80};
  bad.ellipse = {610, 240, 30, 30, 0};  // the blob's rough circle (no fit)
  bad.center_px = {610, 240};
  m.spheres = {ok, bad};
  return m;
}

TEST(Annotate, DrawsFitEdgesCentreAndRejectedRegion) {
  const cv::Mat gray(480, 640, CV_8UC1, cv::Scalar(20));
  const cv::Mat out = annotate_frame(gray, two_spheres(), nullptr);
  ASSERT_EQ(out.size(), gray.size());
  ASSERT_EQ(out.type(), CV_8UC3);
  // Edge points (yellow) on the circle, over the green fit.
  EXPECT_GT(count_colour(out, {155, 195, 90, 90}, {0, 230, 255}), 40);
  EXPECT_GT(count_colour(out, {155, 195, 90, 90}, {80, 220, 60}), 20);
  // The centre marker (cyan-blue) at the centre, nothing drawn far inside the circle otherwise.
  EXPECT_GT(count_colour(out, {195, 235, 11, 11}, {255, 200, 0}), 5);
  // The rejected blob: magenta region box.
  EXPECT_GT(count_colour(out, {555, 195, 90, 90}, {220, 60, 230}), 60);
  // A status line across the top.
  EXPECT_GT(count_colour(out, {0, 0, 640, 12}, {255, 255, 255}, 60), 20);
}

TEST(Annotate, DownscalesAndSurvivesEmptyFrames) {
  const cv::Mat gray(480, 640, CV_8UC1, cv::Scalar(20));
  AnnotateOptions o;
  o.width = 320;
  EXPECT_EQ(annotate_frame(gray, two_spheres(), nullptr, o).size(), cv::Size(320, 240));
  Measurement err;
  err.status = MeasureStatus::error;
  err.error = "frame corrupt";
  const cv::Mat out = annotate_frame(cv::Mat(), err, nullptr);
  EXPECT_EQ(out.size(), cv::Size(640, 480));
  EXPECT_NE(frame_status_line(err).find("error: frame corrupt"), std::string::npos);
}

TEST(Annotate, SigmaIsTheSpheresReported3dSigmaWhenItHasOne) {
  EXPECT_FALSE(sphere_sigma_mm(SphereResult{}).has_value());  // NaN: not computed
  SphereResult r;
  r.sigma_3d_mm = 0.0042;
  ASSERT_TRUE(sphere_sigma_mm(r).has_value());
  EXPECT_DOUBLE_EQ(*sphere_sigma_mm(r), 0.0042);
}

}  // namespace
}  // namespace sphered
