#pragma once
// The geometry types every layer shares: an ellipse and a conic in pixels.
// Value types; the conic helpers are pure functions (any thread).
#include <optional>

#include <opencv2/core.hpp>

namespace sphered {

// Ellipse in pixels: centre, semi-axes a >= b, angle of the a-axis from +x
// towards +y (image y points down), degrees in [0, 180).
struct Ellipse {
  double cx = 0, cy = 0, a = 0, b = 0, angle_deg = 0;
};

// A x^2 + B xy + C y^2 + D x + E y + F = 0 (scale arbitrary; the fits return
// conics scaled to A + C = 1, so the inside of the ellipse is negative).
// Conics of small ellipses far from the origin carry ~(|centre|/a)^2 relative
// rounding in their coefficients: keep coordinates in pixels, not sub-units.
struct Conic {
  double A = 0, B = 0, C = 0, D = 0, E = 0, F = 0;
  // Symmetric 3x3 matrix M with [x y 1] M [x y 1]^T = 0.
  cv::Matx33d matrix() const;
  static Conic from_matrix(const cv::Matx33d& m);
  bool is_ellipse() const { return B * B - 4 * A * C < 0; }
  cv::Point2d center() const;              // (2CD - BE)/(B^2-4AC), (2AE - BD)/(B^2-4AC); non-finite unless central
  std::optional<Ellipse> ellipse() const;  // nullopt unless a real ellipse
  // Conic with x' = s (x - t): same curve expressed in scaled/shifted coords
  // (the result is multiplied through by s^2).
  Conic transformed(cv::Point2d t, double s) const;
};
// Scaled so that the conic's value is (x'/a)^2 + (y'/b)^2 - 1 in the ellipse frame.
Conic conic_from_ellipse(const Ellipse& e);

bool all_finite(const Conic& c);
Conic scaled(const Conic& c, double s);  // every coefficient times s (the same curve)
double wrap_angle_deg(double deg);       // into [0, 180)

}  // namespace sphered
