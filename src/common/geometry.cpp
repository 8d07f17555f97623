#include "sphered/geometry.hpp"

#include <cmath>
#include <numbers>

namespace sphered {

bool all_finite(const Conic& c) {
  return std::isfinite(c.A) && std::isfinite(c.B) && std::isfinite(c.C) && std::isfinite(c.D) && std::isfinite(c.E) &&
         std::isfinite(c.F);
}

Conic scaled(const Conic& c, double s) { return {c.A * s, c.B * s, c.C * s, c.D * s, c.E * s, c.F * s}; }

double wrap_angle_deg(double deg) {
  deg = std::fmod(deg, 180.0);
  if (deg < 0) deg += 180.0;
  if (deg >= 180.0) deg = 0.0;  // fmod + 180 can round up to exactly 180
  return deg;
}

cv::Matx33d Conic::matrix() const { return {A, B / 2, D / 2, B / 2, C, E / 2, D / 2, E / 2, F}; }

Conic Conic::from_matrix(const cv::Matx33d& m) {
  // Symmetrise implicitly: only m + m^T defines the quadratic form.
  Conic c;
  c.A = m(0, 0);
  c.B = m(0, 1) + m(1, 0);
  c.C = m(1, 1);
  c.D = m(0, 2) + m(2, 0);
  c.E = m(1, 2) + m(2, 1);
  c.F = m(2, 2);
  return c;
}

cv::Point2d Conic::center() const {
  const double den = B * B - 4 * A * C;
  return {(2 * C * D - B * E) / den, (2 * A * E - B * D) / den};
}

std::optional<Ellipse> Conic::ellipse() const {
  if (!all_finite(*this)) return std::nullopt;
  // Work on a copy scaled so that the quadratic part is positive definite.
  Conic c = (A + C < 0) ? scaled(*this, -1.0) : *this;
  const double det4 = 4 * c.A * c.C - c.B * c.B;  // > 0 for an ellipse
  if (!(det4 > 0)) return std::nullopt;
  const double x0 = (c.B * c.E - 2 * c.C * c.D) / det4;
  const double y0 = (c.B * c.D - 2 * c.A * c.E) / det4;
  const double f0 = c.F + (c.D * x0 + c.E * y0) / 2;  // conic value at the centre
  if (!(f0 < 0)) return std::nullopt;                 // imaginary or a single point
  // Eigenvalues of [[A, B/2], [B/2, C]]: the larger one is computed directly,
  // the smaller as det / larger to avoid cancellation for eccentric ellipses.
  const double rr = std::hypot((c.A - c.C) / 2, c.B / 2);
  const double lmax = (c.A + c.C) / 2 + rr;
  const double lmin = (det4 / 4) / lmax;
  Ellipse e;
  e.cx = x0;
  e.cy = y0;
  e.a = std::sqrt(-f0 / lmin);
  e.b = std::sqrt(-f0 / lmax);
  // q(theta) = (A+C)/2 + rr cos(2 theta - atan2(B, A-C)) is largest at
  // theta = atan2(B, A-C)/2 (minor axis); the major axis is 90 degrees on.
  e.angle_deg = wrap_angle_deg(0.5 * std::atan2(c.B, c.A - c.C) * 180.0 / std::numbers::pi + 90.0);
  if (!std::isfinite(e.a) || !std::isfinite(e.b) || !std::isfinite(e.cx) || !std::isfinite(e.cy)) return std::nullopt;
  return e;
}

Conic Conic::transformed(cv::Point2d t, double s) const {
  // Substitute x = x'/s + t and multiply through by s^2 (the scale is free).
  Conic c;
  c.A = A;
  c.B = B;
  c.C = C;
  c.D = s * (2 * A * t.x + B * t.y + D);
  c.E = s * (B * t.x + 2 * C * t.y + E);
  c.F = s * s * (A * t.x * t.x + B * t.x * t.y + C * t.y * t.y + D * t.x + E * t.y + F);
  return c;
}

Conic conic_from_ellipse(const Ellipse& e) {
  const double th = e.angle_deg * std::numbers::pi / 180.0;
  const double cs = std::cos(th), sn = std::sin(th);
  const double ia = 1.0 / (e.a * e.a), ib = 1.0 / (e.b * e.b);
  Conic c;
  c.A = cs * cs * ia + sn * sn * ib;
  c.B = 2 * cs * sn * (ia - ib);
  c.C = sn * sn * ia + cs * cs * ib;
  c.D = -2 * c.A * e.cx - c.B * e.cy;
  c.E = -c.B * e.cx - 2 * c.C * e.cy;
  c.F = c.A * e.cx * e.cx + c.B * e.cx * e.cy + c.C * e.cy * e.cy - 1;
  return c;
}

}  // namespace sphered
