#pragma once
// Double-precision ellipse fitting on (undistorted) edge points.
// Pure functions; thread-safe. fit_ellipse_robust works in a caller-owned
// FitScratch: one per thread that fits (the Pipeline owns one for its
// measurement thread), never shared between concurrent calls.
#include <array>
#include <cstdint>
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
std::optional<Conic> fit_conic_direct(std::span<const cv::Point2d> pts, std::span<const double> weights = {});

struct FitParams {
  int min_points = 24;             // fit.min_points
  double outlier_sigma = 3.5;      // fit.outlier_sigma: reject |r| > k * robust sigma (MAD)
  double outlier_floor_px = 0.05;  // fit.outlier_floor_px: never reject residuals below this
  int max_rounds = 6;              // fit.max_rounds of reject-and-refit
  bool geometric_refine = true;    // fit.geometric_refine: Gauss-Newton on orthogonal distances
  // Not a config key: the edge operator's main window (px) the points came
  // from. Their noise stays correlated over a length that grows with it (a
  // defocus level's 15 x 15 window shares pixels with neighbours twice as far
  // off as the 7 x 7 does), so the correlation length and the batches that
  // measure it scale with window / 7 (EllipseFit::corr_points).
  double edge_window_px = 7;
};

// The fit's parametrisation: centre and the symmetric shape matrix L of
// c + L u, |u| = 1 (no singularity at circles, where the angle is undefined):
// {cx, cy, l11, l12, l22}, px.
using EllipseParams = std::array<double, 5>;
EllipseParams ellipse_params(const Ellipse& e);
std::optional<Ellipse> ellipse_from_params(const EllipseParams& p);  // nullopt unless L is positive definite

struct EllipseFit {
  bool ok = false;
  std::string reason;  // why !ok
  Conic conic;         // final conic in input coordinates
  Ellipse ellipse;
  double rms_px = 0;  // RMS orthogonal residual of the inliers
  int inliers = 0;
  std::vector<std::uint8_t> inlier_mask;  // one per input point
  // Uncertainty of the fit (docs/accuracy.md): covariance of EllipseParams,
  // px^2, row-major, = noise_px^2 * corr_points * (J^T J)^-1 with J the
  // Jacobian of the inliers' orthogonal distances. All zero when not computed.
  std::array<double, 25> param_cov{};
  double noise_px = 0;  // sd of one edge point's orthogonal residual (inliers, n - 5 dof)
  // The residual's part that is shape, not noise: RMS of the residual's means
  // over the batches of rim corr_points is measured on, less what the points'
  // white noise (at the operator's correlation) gives such a mean. A merged
  // blob, a reflection or a bent edge shows here; a noisy elliptic edge does not.
  double structure_rms_px = 0;
  // Edge points per independent sample: neighbouring points share most of
  // their moment windows, so their noise is correlated along the contour.
  // Estimated per fit from the residuals' batch means over 20 px of rim
  // (x FitParams::edge_window_px / 7), shrunk toward the operator's measured
  // value when the rim is short.
  double corr_points = 1;
  double arc_coverage = 0;  // share of 5-degree sectors (of the ellipse's parameter angle) holding inliers
};

namespace detail {
// Per point: signed orthogonal distance (positive outside), unit outward normal
// at the foot point and the foot point's unit-circle parameter u with
// foot = c + L u, L = R diag(a, b) R^T.
struct FitPointInfo {
  double d, nx, ny, ux, uy;
};
}  // namespace detail

// fit_ellipse_robust's buffers, reused from call to call: the hot path then
// allocates nothing but the returned mask. (Freeing ~250 kB per call lets
// malloc trim the heap, and re-faulting those pages cost more than the fit
// itself.) Not thread-safe: one per thread.
struct FitScratch {
  std::vector<std::uint8_t> finite_mask, mask, new_mask;
  std::vector<double> scratch;
  std::vector<detail::FitPointInfo> info, trial;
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
EllipseFit fit_ellipse_robust(std::span<const cv::Point2d> pts, const FitParams& params, FitScratch& scratch);
// Convenience for tests and one-off fits: a fresh scratch per call (allocates).
EllipseFit fit_ellipse_robust(std::span<const cv::Point2d> pts, const FitParams& params = {});

}  // namespace sphered
