#pragma once
// The simulator's calibration board: a planar checkerboard at a known pose,
// rendered through the same camera model the measurement uses, with exact
// corner positions as ground truth.
//
// Board frame: origin at the first inner corner, x along the columns, y along
// the rows, z out of the board (right-handed); units mm. Inner corner (i, j)
// (column i, row j) sits at (i * square_mm, j * square_mm, 0). Squares extend
// one square beyond the outer inner corners; the square touching corner
// (0, 0) from the top-left is black. A white margin surrounds the squares and
// everything outside the board is `background`.
//
// Rendering is exact area coverage under a per-pixel linearisation of the
// pixel -> board mapping (undistort the pixel centre, then the Jacobian): in
// a pixel crossed by at most one column line and one row line the covered
// areas are computed by polygon clipping, finer structure falls back to
// 16 x 16 supersampling. Only the board's bounding box is worked on.
//
// Pure functions, deterministic for a given seed; thread-safe.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"

namespace sphered::sim {

struct BoardGeometry {
  int cols = 10;            // inner corners per row
  int rows = 7;             // inner corners per column
  double square_mm = 10.0;  // pitch
  double margin_mm = 10.0;  // white border around the squares
};

struct BoardPose {
  cv::Matx33d R = cv::Matx33d::eye();  // board frame -> camera frame rotation
  cv::Vec3d t{0, 0, 200};              // board origin in the camera frame, mm
};

struct BoardSceneSpec {
  CameraModel camera;
  cv::Size size{2592, 1944};
  BoardGeometry board;
  BoardPose pose;
  double black = 30, white = 220, background = 90;  // grey levels
  double blur_sigma_px = 0;                         // Gaussian PSF sigma (0 = none)
  double noise_sigma = 0;                           // additive Gaussian noise, grey levels
  std::uint64_t seed = 1;
};

struct BoardTruth {
  // Distorted pixel positions of the inner corners, OpenCV order for a
  // pattern of (cols, rows): row by row, column index fastest.
  std::vector<cv::Point2d> corners_px;
  // Board frame coordinates of the same corners (z = 0).
  std::vector<cv::Point3d> corners_board_mm;
  cv::Rect bbox;               // distorted-image bounding box of the whole board (with margin)
  bool fully_visible = false;  // board incl. margin (plus blur margin) inside the frame
};

struct RenderedBoard {
  cv::Mat image;  // CV_8UC1
  BoardTruth truth;
};

RenderedBoard render_checkerboard(const BoardSceneSpec& spec);
// Same, before blur, noise and quantisation (tests of the coverage itself).
cv::Mat render_checkerboard_coverage(const BoardSceneSpec& spec, BoardTruth* truth = nullptr);

// Ground truth only (cheap): corners and bounding box for a pose.
BoardTruth board_truth(const BoardSceneSpec& spec);

// A pose that puts the board's centre on the ray through `target_px`
// (distorted pixel) at `distance_mm`, tilted by `tilt_x_deg` about the board's
// x axis, then `tilt_y_deg` about its y axis, then rolled `roll_deg` about the
// optical axis. Used to build view sets for calibration tests.
BoardPose board_pose_towards(const CameraModel& camera, const BoardGeometry& board, cv::Point2d target_px,
                             double distance_mm, double tilt_x_deg, double tilt_y_deg, double roll_deg);

// A Zhang-style view set: `count` poses spread over the field of view (the
// 3 x 3 regions in turn, corner regions pushed as far out as the board fits),
// tilted by 20-45 degrees, at distances where the board fills a good part of
// the image. Every returned pose has the board (with margin) fully visible.
// Deterministic for a given seed.
std::vector<BoardPose> spread_board_poses(const CameraModel& camera, cv::Size size, const BoardGeometry& board,
                                          int count, std::uint64_t seed);

}  // namespace sphered::sim
