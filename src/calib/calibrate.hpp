#pragma once
// Camera calibration from checkerboard views (Zhang's method, OpenCV's
// implementation): the engine behind tools/sphered-calibrate.
//
// OpenCV does the numerical work (findChessboardCorners + cornerSubPix,
// calibrateCamera with the 5-term model k1, k2, p1, p2, k3 and its standard
// deviations). This unit adds what a product needs around it: input checks
// with messages that name files, per-view error screening and optional
// rejection, a field-of-view coverage check, and output in the exact
// `calibration:` shape sphered's config loader reads, plus metadata.
//
// Errors: bad input (no images, mixed sizes, too few usable views, bad board
// text) throws InputError (the tool exits 2); anything else that throws is
// unexpected (exit 1). Functions are reentrant; they share no state.
#include <array>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"

namespace sphered::calib {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct BoardSpec {
  int cols = 0;          // inner corners along a row (squares per row - 1)
  int rows = 0;          // inner corners along a column
  double square_mm = 0;  // pitch
};
// "COLSxROWS" (inner corners, e.g. "10x7" for a board of 11 x 8 squares).
BoardSpec parse_board(const std::string& text, double square_mm);
std::string to_string(const BoardSpec& b);  // "10x7"

// Board corners with sub-pixel refinement, in OpenCV's order; empty when the
// whole board is not found. Large images are searched at reduced resolution
// (findChessboardCorners' cost grows steeply with size) and the corners are
// then refined at full resolution, so nothing is lost in accuracy.
std::vector<cv::Point2f> detect_corners(const cv::Mat& gray, const BoardSpec& board);

struct View {
  std::string name;                  // image file name (for messages)
  std::vector<cv::Point2f> corners;  // detect_corners() output
};

// Images read from a folder, before calibration.
struct ViewSet {
  std::vector<View> views;              // boards found, in file-name order
  std::vector<std::string> no_board;    // images read but without a (complete) board
  std::vector<std::string> unreadable;  // files with an image extension that did not decode
  cv::Size image_size;
  int images_total = 0;
  std::string first_image_path;  // first image with a board (for previews)
};
// Reads every image in `dir` (png, bmp, tif/tiff, jpg/jpeg, pgm/pnm/ppm; by
// name order) and detects the board. Throws InputError when the folder has no
// images or the images differ in size (the message names the files of each size).
// `progress` (optional) is called once per image after detection.
ViewSet load_views(const std::string& dir, const BoardSpec& board,
                   const std::function<void(const std::string& name, bool found)>& progress = {});

struct CalibrationOptions {
  int min_views = 10;  // fewer usable views is an InputError
  bool reject_outliers = false;
  // A view is flagged when its RMS error exceeds both outlier_ratio x the
  // median view error and the median + outlier_sigma robust sigmas (1.4826 MAD),
  // so neither a very tight nor a naturally spread set triggers on noise.
  double outlier_ratio = 2.5;
  double outlier_sigma = 5.0;
  // Coverage: a region of the 3 x 3 image grid needs corners from at least
  // this many views; an image corner is reached when some corner lies within
  // corner_zone x (half the image diagonal) of it.
  int min_region_views = 2;
  double corner_zone = 0.25;
};

struct ViewError {
  std::string name;
  double rms_px = 0;  // RMS reprojection error of this view (final model if used, else the model it was rejected from)
  bool outlier = false;  // flagged as far above the rest
  bool used = true;      // part of the final calibration
};

struct Coverage {
  static constexpr std::array<const char*, 9> kRegionNames{
      "top-left", "top", "top-right", "left", "centre", "right", "bottom-left", "bottom", "bottom-right"};
  static constexpr std::array<const char*, 4> kCornerNames{"top-left", "top-right", "bottom-right", "bottom-left"};
  std::array<int, 9> region_views{};      // 3 x 3 grid, row by row: views with a corner in the region
  std::array<double, 4> corner_gap_px{};  // image corner -> nearest detected corner (kCornerNames order)
  double radial_reach = 0;  // farthest corner's distance from the principal point / that of the farthest image corner
  std::vector<std::string> warnings;  // human-readable, one per problem
};
Coverage check_coverage(const std::vector<View>& views, cv::Size image_size, cv::Point2d principal_point,
                        const CalibrationOptions& opt);

struct CalibrationResult {
  CameraModel camera;                      // image_size set
  double rms_px = 0;                       // overall RMS reprojection error of the final calibration
  std::array<double, 4> std_intrinsics{};  // standard deviations of fx, fy, cx, cy (px)
  std::array<double, 5> std_dist{};        // of k1, k2, p1, p2, k3
  std::vector<ViewError> views;            // every view given, in input order
  int views_used = 0;
  double outlier_threshold_px = 0;  // of the first calibration (all views)
  Coverage coverage;                // of the views used
  BoardSpec board;
  std::string date;  // ISO 8601 UTC, when calibrated
  // Copied from the ViewSet by calibrate_views(const ViewSet&, ...):
  int images_total = 0;
  std::vector<std::string> no_board, unreadable;
};

// Calibrates from detected views. Throws InputError when fewer than
// opt.min_views views are given or remain after rejection.
CalibrationResult calibrate_views(const std::vector<View>& views, cv::Size image_size, const BoardSpec& board,
                                  const CalibrationOptions& opt);
CalibrationResult calibrate_views(const ViewSet& set, const BoardSpec& board, const CalibrationOptions& opt);

// The output file: `calibration:` with exactly camera_matrix, dist_coeffs and
// image_size (what load_config's calibration_file: reads; numbers written
// with round-trip precision), and `metadata:` with everything else.
std::string to_yaml(const CalibrationResult& r);
void write_yaml(const std::string& path, const CalibrationResult& r);  // throws std::runtime_error on I/O failure
// The same facts as a report for a person (the tool prints it on stdout).
std::string summary(const CalibrationResult& r);

// `image` undistorted with `camera` into the same K (sphered's "undistorted
// pixel" convention), for a person to check that straight lines are straight.
cv::Mat undistort_preview(const cv::Mat& image, const CameraModel& camera);

}  // namespace sphered::calib
