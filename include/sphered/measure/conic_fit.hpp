#pragma once
// Double-precision ellipse fitting on (undistorted) edge points.
// Pure functions; thread-safe.
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace sphered {

// Ellipse in pixels: centre, semi-axes a >= b, angle of the a-axis from +x
// towards +y (image y points down), degrees in [0, 180).
struct Ellipse {
  double cx = 0, cy = 0, a = 0, b = 0, angle_deg = 0;
};

// A x^2 + B xy + C y^2 + D x + E y + F = 0 (scale arbitrary).
struct Conic {
  double A = 0, B = 0, C = 0, D = 0, E = 0, F = 0;
  // Symmetric 3x3 matrix M with [x y 1] M [x y 1]^T = 0.
  cv::Matx33d matrix() const;
  static Conic from_matrix(const cv::Matx33d& m);
  bool is_ellipse() const { return B * B - 4 * A * C < 0; }
  cv::Point2d center() const;             // (2CD - BE)/(B^2-4AC), (2AE - BD)/(B^2-4AC)
  std::optional<Ellipse> ellipse() const; // nullopt unless a real ellipse
  // Conic with x' = s (x - t): same curve expressed in scaled/shifted coords.
  Conic transformed(cv::Point2d t, double s) const;
};
Conic conic_from_ellipse(const Ellipse& e);

// Orthogonal (geometric) distance from p to the ellipse, >= 0. Exact (Newton on
// the foot-point equation), robust for near-circles.
double ellipse_distance(const Ellipse& e, cv::Point2d p);

// Fitzgibbon's direct least-squares ellipse fit in Halir-Flusser form, on
// coordinates normalised to zero mean / unit RMS radius. Optional weights.
// nullopt if fewer than 6 points or the system is degenerate.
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
EllipseFit fit_ellipse_robust(std::span<const cv::Point2d> pts, const FitParams& params = {});

}  // namespace sphered
