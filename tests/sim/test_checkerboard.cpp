// The calibration board renderer: exact coverage, corners that agree with what
// a detector finds in the rendered image, and a view set that spans the field.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "calib_views.hpp"
#include "calib/calibrate.hpp"
#include "sim/checkerboard.hpp"

using namespace sphered;

namespace {

// Pinhole camera without distortion: the pixel -> board map is affine for a
// board parallel to the image, so area coverage can be checked in closed form.
CameraModel pinhole() {
  CameraModel c;
  c.fx = c.fy = 1000;
  c.cx = 320, c.cy = 240;
  return c;
}

sim::BoardSceneSpec fronto(double edge_x_px, double edge_y_px, double roll_deg = 0) {
  sim::BoardSceneSpec s;
  s.camera = pinhole();
  s.size = {640, 480};
  s.board = {6, 4, 10.0, 5.0};
  s.black = 20, s.white = 220, s.background = 100;
  const double a = roll_deg * std::numbers::pi / 180;
  s.pose.R = cv::Matx33d(std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1);
  // Corner (0, 0) of the board images at (edge_x_px, edge_y_px): Z = 200 mm, 5 px per mm.
  s.pose.t = cv::Vec3d((edge_x_px - 320) / 5.0, (edge_y_px - 240) / 5.0, 200);
  return s;
}

}  // namespace

TEST(Checkerboard, PixelsOnAnEdgeAndAtACornerHoldTheirExactAreaFractions) {
  // Inner corner (0, 0) at (300.3, 200.7): pixel (300, y) is 0.8 left of the
  // column line; pixel (x, 201) is 0.2 above the row line.
  const auto s = fronto(300.3, 200.7);
  const cv::Mat f = sim::render_checkerboard_coverage(s);
  const double b = s.black, w = s.white;
  // Row 190 lies in the top row of squares: black left of u = 0, white right.
  EXPECT_NEAR(f.at<float>(190, 300), 0.8 * b + 0.2 * w, 1e-3);
  EXPECT_NEAR(f.at<float>(190, 299), b, 1e-3);
  EXPECT_NEAR(f.at<float>(190, 301), w, 1e-3);
  // Column 290 lies in the first column of squares: black above v = 0, white below.
  EXPECT_NEAR(f.at<float>(201, 290), 0.2 * b + 0.8 * w, 1e-3);
  // The corner pixel: black top-left and bottom-right, white elsewhere.
  const double black_area = 0.8 * 0.2 + 0.2 * 0.8;
  EXPECT_NEAR(f.at<float>(201, 300), black_area * b + (1 - black_area) * w, 1e-3);
  // The outer edge of the white margin against the background:
  // margin 5 mm = 25 px beyond the squares (which start 10 mm = 50 px left of u = 0).
  const double margin_edge_x = 300.3 - 50 - 25;  // 225.3: pixel 225 is 0.8 background, 0.2 white
  EXPECT_NEAR(f.at<float>(230, 225), 0.8 * s.background + 0.2 * w, 1e-3);
  EXPECT_NEAR(f.at<float>(230, std::lround(margin_edge_x) + 2), w, 1e-3);
}

TEST(Checkerboard, TotalIntensityOfARolledBoardEqualsTheAnalyticArea) {
  // Rolled 17 degrees, the edges cross pixels at every angle; the map is still
  // affine, so the image integral must equal the areas times the levels.
  const auto s = fronto(222.37, 131.61, 17);
  const cv::Mat f = sim::render_checkerboard_coverage(s);
  const double px_per_mm = 5.0;
  const int squares = (s.board.cols + 1) * (s.board.rows + 1);
  const int black_squares = (squares + 1) / 2;  // the corner square is black and both counts are odd x even
  const double sq_px2 = std::pow(s.board.square_mm * px_per_mm, 2);
  const double board_w = (s.board.cols + 1) * s.board.square_mm + 2 * s.board.margin_mm;
  const double board_h = (s.board.rows + 1) * s.board.square_mm + 2 * s.board.margin_mm;
  const double board_px2 = board_w * board_h * px_per_mm * px_per_mm;
  const double white_px2 = board_px2 - black_squares * sq_px2;
  const double expected =
      black_squares * sq_px2 * s.black + white_px2 * s.white + (s.size.area() - board_px2) * s.background;
  ASSERT_EQ(squares, 35);
  EXPECT_NEAR(cv::sum(f)[0] / expected, 1.0, 1e-7);
}

TEST(Checkerboard, DetectedCornersAgreeWithTheTruthThroughTheDistortion) {
  // The paper's strongly distorted camera, tilted boards in the corners and the
  // centre: the corners a sub-pixel detector finds in the rendered image must
  // sit on the projected truth. A distortion applied the wrong way round or a
  // biased coverage would show up as pixels, not hundredths.
  const CameraModel cam = calibtest::paper_camera();
  const auto poses = sim::spread_board_poses(cam, {2592, 1944}, calibtest::paper_board(), 9, 7);
  double ss = 0, worst = 0;
  int n = 0;
  for (int k : {0, 2, 8}) {  // top-left corner, bottom-right corner, centre
    const sim::RenderedBoard r =
        sim::render_checkerboard(calibtest::paper_scene(poses[static_cast<std::size_t>(k)], k));
    ASSERT_TRUE(r.truth.fully_visible);
    const auto found = calib::detect_corners(r.image, calibtest::paper_spec());
    ASSERT_EQ(found.size(), r.truth.corners_px.size()) << "view " << k;
    // The detector may start from either end of the board.
    const std::size_t N = found.size();
    double fwd = 0, rev = 0;
    for (std::size_t i = 0; i < N; ++i) {
      fwd += cv::norm(cv::Point2d(found[i]) - r.truth.corners_px[i]);
      rev += cv::norm(cv::Point2d(found[i]) - r.truth.corners_px[N - 1 - i]);
    }
    for (std::size_t i = 0; i < N; ++i) {
      const double e = cv::norm(cv::Point2d(found[i]) - r.truth.corners_px[fwd <= rev ? i : N - 1 - i]);
      ss += e * e;
      worst = std::max(worst, e);
      ++n;
    }
  }
  const double rms = std::sqrt(ss / n);
  RecordProperty("corner_rms_px", std::to_string(rms));
  EXPECT_LT(rms, 0.04);
  EXPECT_LT(worst, 0.15);
}

TEST(Checkerboard, NoiseIsSeededAndHasTheRequestedSigma) {
  auto s = fronto(300.3, 200.7);
  s.noise_sigma = 4;
  s.seed = 11;
  const cv::Mat a = sim::render_checkerboard(s).image, b = sim::render_checkerboard(s).image;
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);
  s.seed = 12;
  const cv::Mat c = sim::render_checkerboard(s).image;
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0);
  // Far from the board the image is background plus noise.
  cv::Scalar mean, sd;
  cv::meanStdDev(a(cv::Rect(0, 440, 640, 40)), mean, sd);
  EXPECT_NEAR(mean[0], s.background, 0.1);
  EXPECT_NEAR(sd[0], 4.0, 0.15);
}

TEST(Checkerboard, BoardBehindTheCameraIsNotDrawn) {
  auto s = fronto(300, 200);
  s.pose.t[2] = -200;
  const sim::RenderedBoard r = sim::render_checkerboard(s);
  EXPECT_FALSE(r.truth.fully_visible);
  EXPECT_EQ(cv::norm(r.image - s.background, cv::NORM_INF), 0);
}

TEST(Checkerboard, SpreadPosesFitTheFrameTiltAndReachTheImageCorners) {
  const CameraModel cam = calibtest::paper_camera();
  const cv::Size size(2592, 1944);
  const auto poses = sim::spread_board_poses(cam, size, calibtest::paper_board(), 30, 42);
  ASSERT_EQ(poses.size(), 30u);
  const std::array<cv::Point2d, 4> corners{cv::Point2d{0, 0}, {2591, 0}, {2591, 1943}, {0, 1943}};
  std::array<double, 4> gap{1e9, 1e9, 1e9, 1e9};
  for (const auto& p : poses) {
    sim::BoardSceneSpec s = calibtest::paper_scene(p, 0);
    const sim::BoardTruth t = sim::board_truth(s);
    EXPECT_TRUE(t.fully_visible);
    // Angle between the board normal and the optical axis.
    const double tilt = std::acos(std::abs(p.R(2, 2))) * 180 / std::numbers::pi;
    EXPECT_GT(tilt, 15);
    EXPECT_LT(tilt, 50);
    for (std::size_t k = 0; k < 4; ++k)
      for (const auto& c : t.corners_px) gap[k] = std::min(gap[k], cv::norm(c - corners[k]));
  }
  // Within a quarter of the half-diagonal of every image corner: the same rule
  // as the calibration tool's coverage check.
  for (double g : gap) EXPECT_LT(g, 0.25 * 0.5 * std::hypot(2592, 1944));
}
