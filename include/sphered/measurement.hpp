#pragma once
// The result of measuring one frame. A value type: produced by Pipeline on the
// measurement thread, then published (immutable) through ResultStore.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/frame.hpp"
#include "sphered/geometry.hpp"
#include "sphered/target.hpp"

namespace sphered {

enum class MeasureStatus : std::uint8_t { ok, no_sphere, error };
inline constexpr EnumTable<MeasureStatus, 3> kMeasureStatusNames{
    {{MeasureStatus::ok, "ok"}, {MeasureStatus::no_sphere, "no_sphere"}, {MeasureStatus::error, "error"}}};
const char* to_string(MeasureStatus s);

struct SphereResult {
  // Stable id (docs/targets.md): a target's spheres are numbered by the
  // target geometry (target t's sphere k is target_first_id(t) + k); any other
  // sphere keeps its id while it is tracked from frame to frame and a new one
  // gets the lowest free id (above the targets' ids).
  int id = 0;
  int target = -1;         // index of the configured target it belongs to, -1 = none
  int target_sphere = -1;  // which of that target's spheres
  bool valid = false;
  std::string reason;  // why !valid (plausibility, fit, border, ...)
  // ellipse, conic and center_px are in undistorted pixels once fitted
  // (fitted()); a blob rejected before any fit (cut by the border, rejected by
  // the segmentation, too few edge points or no ellipse fit, a clipped edge) reports the segmentation's own
  // circle instead, in the raw frame's (distorted) pixels, with a zero conic.
  Ellipse ellipse;
  Conic conic;
  cv::Point2d center_px;  // corrected projected sphere centre
  cv::Point2d ellipse_center_px;
  cv::Vec3d position_mm;  // camera frame (valid spheres only)
  int edge_points = 0;    // inliers used by the fit
  double fit_rms_px = 0;
  double edge_width_px = 0;  // estimated blur width used for the ramp correction
  cv::Rect roi;              // distorted-image region searched
  // Uncertainty (issue #11; docs/accuracy.md): 1 sigma of center_px and of
  // position_mm per axis, and the 3D 1 sigma (sqrt of the covariance's
  // trace); NaN when not computed (the sphere was rejected before).
  cv::Point2d sigma_px{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  cv::Vec3d sigma_mm{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                     std::numeric_limits<double>::quiet_NaN()};
  double sigma_3d_mm = std::numeric_limits<double>::quiet_NaN();
  // The full 3x3 covariance of position_mm (mm^2; sigma_mm is the root of its
  // diagonal). The range error lies along the line of sight, so an off-axis
  // sphere's x, y and z errors are strongly correlated: a rigid target's pose
  // weights by this (docs/targets.md). NaN when not computed.
  cv::Matx33d cov_mm = cv::Matx33d::all(std::numeric_limits<double>::quiet_NaN());
  double free_rim = 1;  // share of the rim the fit used (< 1: partially occluded)
  // Passed the fit, the sphere solution and the shape test: a sphere even when
  // rejected later (range, free rim, uncertainty). Not published; the cold
  // search uses it to choose between its two reports.
  bool sphere_shaped = false;
  bool fitted() const { return conic.A != 0 || conic.B != 0 || conic.C != 0; }
  // Robot base frame (issue #12): set only with `registration:` configured and
  // for valid spheres, NaN otherwise. sigma_base_mm: per-axis 1 sigma of
  // position_base_mm, the measurement's and the registration's together.
  cv::Vec3d position_base_mm{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::quiet_NaN()};
  cv::Vec3d sigma_base_mm{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                          std::numeric_limits<double>::quiet_NaN()};
  double sigma_base_3d_mm = std::numeric_limits<double>::quiet_NaN();  // sqrt of the base-frame covariance's trace
  // The edge points the fit accepted (its inliers), in distorted image pixels,
  // so they can be drawn on the raw frame. Filled only when the Pipeline was
  // asked to (Pipeline::set_collect_edges: annotation, the status page); empty
  // otherwise, and never written to JSON.
  std::vector<cv::Point2f> edge_px;
};

struct SphereDistance {
  int a = 0, b = 0;
  double d_mm = 0;
};

struct Measurement {
  FrameMetadata frame;  // the frame this came from
  MeasureStatus status = MeasureStatus::no_sphere;
  std::string error;  // status == error: why
  std::vector<SphereResult> spheres;
  std::vector<SphereDistance> distances;  // every pair of valid spheres, by id, a < b
  std::vector<TargetResult> targets;      // one per configured target, in config order
  double total_ms = 0;                    // processing time of Pipeline::measure
  std::uint16_t trigger_tag = 0;          // echoed from the PLC trigger (0 in continuous mode)
  bool base_frame = false;                // registration: applied, spheres carry position_base_mm (issue #12)
};

}  // namespace sphered
