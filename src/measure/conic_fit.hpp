#pragma once
// Double-precision ellipse fitting on (undistorted) edge points.
// Pure functions; thread-safe (fit_ellipse_robust keeps per-thread scratch
// buffers, so concurrent calls from different threads never share state).
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/geometry.hpp"

namespace sphered {

// Orthogonal (geometric) distance from p to the ellipse, >= 0. Exact (Newton on
// Eberly's foot-point equation, safeguarded), robust for near-circles and for
// interior points of eccentric ellipses. b = 0 is the segment; NaN for
// non-finite input or negative axes.
double ellipse_distance(const Ellipse& e, cv::Point2d p);

// Fitzgibbon's direct least-squares ellipse fit in Halir-Flusser form, on
// coordinates normalised to zero mean / unit RMS radius. Optional weights
// (one per point, >= 0; zero removes the point). Non-finite points are ignored.
// nullopt if fewer than 6 usable points, points collinear/coincident, or the
// result is not a real ellipse. Does not use cv::fitEllipseDirect (OpenCV 4.6
// returns fitEllipse's result for >= 200 near-circular points).
std::optional<Conic> fit_conic_direct(std::span<const cv::Point2d> pts,
                                      std::span<const double> weights = {});

struct FitParams {
  int min_points = 24;            // fit.min_points
  double outlier_sigma = 3.5;     // fit.outlier_sigma: reject |r| > k * robust sigma (MAD)
  double outlier_floor_px = 0.05; // fit.outlier_floor_px: never reject residuals below this
  int max_rounds = 6;             // fit.max_rounds of reject-and-refit
  bool geometric_refine = true;   // fit.geometric_refine: Gauss-Newton on orthogonal distances
};

struct EllipseFit {
  bool ok = false;
  std::string reason;             // why !ok
  Conic conic;                    // final conic in input coordinates
  Ellipse ellipse;
  double rms_px = 0;              // RMS orthogonal residual of the inliers
  int inliers = 0;
  std::vector<std::uint8_t> inlier_mask;  // one per input point
};

// Direct fit + iterative outlier rejection (+ optional geometric refinement).
//  1. direct fit on all finite points;
//  2. signed orthogonal residuals of every point; inliers are those within
//     max(outlier_sigma * 1.4826 * MAD, outlier_floor_px) of the median
//     residual; refit on the inliers; repeat until the set is stable
//     (max_rounds). Rejected points can return when the fit improves;
//  3. geometric_refine: Levenberg-Marquardt on (centre, 2x2 shape matrix) -
//     no singularity at circles - minimising the orthogonal distances of the
//     inliers; removes the algebraic fit's bias (tests measure it). The inlier
//     set is re-checked against the refined ellipse.
// Never throws; ok = false with a reason for too few points/inliers,
// collinear input or a conic that is not an ellipse. Non-finite points are
// ignored and marked as outliers. Cost: one or two passes over the points
// (exact foot points) plus a few hundred ns of fixed work.
EllipseFit fit_ellipse_robust(std::span<const cv::Point2d> pts, const FitParams& params = {});

}  // namespace sphered
