#include "measure/sphere.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Dense>

namespace sphered {

const char* to_string(CenterMethod m) { return enum_name(kCenterMethodNames, m); }

std::optional<CenterMethod> center_method_from_string(std::string_view s) { return enum_value(kCenterMethodNames, s); }

namespace {

SphereSolution failure(std::string why) {
  SphereSolution s;
  s.ok = false;
  s.reason = std::move(why);
  return s;
}

bool finite(const Conic& c) {
  return std::isfinite(c.A) && std::isfinite(c.B) && std::isfinite(c.C) && std::isfinite(c.D) && std::isfinite(c.E) &&
         std::isfinite(c.F);
}

bool valid_camera(const CameraModel& cam) {
  return std::isfinite(cam.fx) && std::isfinite(cam.fy) && std::isfinite(cam.cx) && std::isfinite(cam.cy) &&
         cam.fx > 0 && cam.fy > 0;
}

// The conic in normalised image coordinates (f = 1, principal point at the
// origin): Q = K^T C K, scaled to unit Frobenius norm.
Eigen::Matrix3d normalised_cone(const Conic& conic_px, const CameraModel& cam) {
  const cv::Matx33d c = conic_px.matrix();
  Eigen::Matrix3d C, K;
  C << c(0, 0), c(0, 1), c(0, 2), c(1, 0), c(1, 1), c(1, 2), c(2, 0), c(2, 1), c(2, 2);
  K << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1;
  Eigen::Matrix3d Q = K.transpose() * C * K;
  Q = 0.5 * (Q + Q.transpose());
  const double nq = Q.norm();
  if (nq > 0) Q /= nq;
  return Q;
}

Conic conic_from_eigen(const Eigen::Matrix3d& m) {
  return Conic::from_matrix(
      cv::Matx33d(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), m(2, 0), m(2, 1), m(2, 2)));
}

SphereSolution finish(const cv::Vec3d& dir_unit, double range_mm, double sin_theta, const CameraModel& cam) {
  SphereSolution s;
  s.position_mm = dir_unit * range_mm;
  s.range_mm = range_mm;
  s.half_angle_rad = std::asin(std::clamp(sin_theta, 0.0, 1.0));
  s.center_px = project_undistorted(s.position_mm, cam);
  if (!std::isfinite(s.position_mm[0]) || !std::isfinite(s.position_mm[1]) || !std::isfinite(s.position_mm[2]) ||
      !std::isfinite(s.center_px.x) || !std::isfinite(s.center_px.y))
    return failure("non-finite solution");
  s.ok = true;
  return s;
}

bool check_inputs(const Conic& conic_px, const CameraModel& cam, double radius_mm, std::string& why) {
  if (!(radius_mm > 0) || !std::isfinite(radius_mm)) {
    why = "sphere radius must be positive";
    return false;
  }
  if (!valid_camera(cam)) {
    why = "invalid camera intrinsics";
    return false;
  }
  if (!finite(conic_px)) {
    why = "non-finite conic";
    return false;
  }
  if (!conic_px.is_ellipse()) {
    why = "conic is not an ellipse";
    return false;
  }
  return true;
}

}  // namespace

cv::Point2d project_undistorted(const cv::Vec3d& X, const CameraModel& cam) {
  return {cam.fx * X[0] / X[2] + cam.cx, cam.fy * X[1] / X[2] + cam.cy};
}

double sphere_distance_mm(const cv::Vec3d& a, const cv::Vec3d& b) { return cv::norm(a - b); }

Conic sphere_image_conic(const cv::Vec3d& X, double radius_mm, const CameraModel& cam) {
  // A ray m (normalised coords, z = 1) touches the sphere iff its angle to X
  // is the cone half-angle: (m.X)^2 = |m|^2 (|X|^2 - R^2).
  const double L = X.dot(X) - radius_mm * radius_mm;
  Eigen::Matrix3d Q;
  const Eigen::Vector3d x(X[0], X[1], X[2]);
  Q = L * Eigen::Matrix3d::Identity() - x * x.transpose();
  Eigen::Matrix3d Kinv;
  Kinv << 1 / cam.fx, 0, -cam.cx / cam.fx, 0, 1 / cam.fy, -cam.cy / cam.fy, 0, 0, 1;
  const Eigen::Matrix3d C = Kinv.transpose() * Q * Kinv;
  Conic c = conic_from_eigen(0.5 * (C + C.transpose()));
  const double tr = c.A + c.C;
  if (tr != 0 && std::isfinite(tr)) c = Conic{c.A / tr, c.B / tr, c.C / tr, c.D / tr, c.E / tr, c.F / tr};
  return c;
}

SphereSolution solve_sphere_cone(const Conic& conic_px, const CameraModel& cam, double radius_mm) {
  std::string why;
  if (!check_inputs(conic_px, cam, radius_mm, why)) return failure(why);
  const Eigen::Matrix3d Q = normalised_cone(conic_px, cam);
  if (!Q.allFinite()) return failure("non-finite cone matrix");
  // Q ~ (|X|^2 - R^2) I - X X^T: eigenvalue -R^2 along X, |X|^2 - R^2 twice
  // across. The overall sign of the conic is free, so accept either signature.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Q);
  if (es.info() != Eigen::Success) return failure("eigen-decomposition failed");
  const Eigen::Vector3d ev = es.eigenvalues();  // ascending
  double lpar = 0, lperp = 0;
  Eigen::Vector3d v;
  if (ev[0] < 0 && ev[1] > 0) {
    lpar = -ev[0];
    lperp = 0.5 * (ev[1] + ev[2]);
    v = es.eigenvectors().col(0);
  } else if (ev[1] < 0 && ev[2] > 0) {
    lpar = ev[2];
    lperp = -0.5 * (ev[0] + ev[1]);
    v = es.eigenvectors().col(2);
  } else {
    return failure("conic is not the image of a sphere (cone signature)");
  }
  // With lpar = |lambda_axis| and lperp the mean of the other two (signs
  // normalised), sin^2 theta = R^2 / |X|^2 = lpar / (lpar + lperp).
  const double sin2 = lpar / (lpar + lperp);
  if (!(sin2 > 0 && sin2 < 1)) return failure("cone half-angle out of range");
  if (v[2] < 0) v = -v;
  if (!(v[2] > 0)) return failure("sphere centre not in front of the camera");
  const double sin_theta = std::sqrt(sin2);
  return finish(cv::Vec3d(v[0], v[1], v[2]), radius_mm / sin_theta, sin_theta, cam);
}

SphereSolution solve_sphere_vieta(const Conic& conic_px, const CameraModel& cam, double radius_mm) {
  std::string why;
  if (!check_inputs(conic_px, cam, radius_mm, why)) return failure(why);
  // The paper's construction, in normalised coordinates (f = 1) so that it
  // holds for fx != fy: principal point, ellipse centre and projected sphere
  // centre are collinear.
  const Eigen::Matrix3d Qm = normalised_cone(conic_px, cam);
  if (!Qm.allFinite()) return failure("non-finite cone matrix");
  const Conic q = conic_from_eigen(Qm);
  if (!q.is_ellipse()) return failure("normalised conic is not an ellipse");
  const cv::Point2d ce = q.center();
  if (!std::isfinite(ce.x) || !std::isfinite(ce.y)) return failure("ellipse centre undefined");
  // The line y = k x of eq. (12) as a unit direction: no special case for
  // vertical lines. On the optical axis (centre at the principal point) every
  // line through it is a symmetry axis; take the x axis.
  const double rc = std::hypot(ce.x, ce.y);
  const double ux = rc > 1e-12 ? ce.x / rc : 1.0, uy = rc > 1e-12 ? ce.y / rc : 0.0;
  // Points s*u on the conic: qa s^2 + 2 qb s + qc = 0. Roots by the stable
  // quadratic formula and Vieta's product s1 s2 = qc / qa.
  const double qa = q.A * ux * ux + q.B * ux * uy + q.C * uy * uy;
  const double qb = 0.5 * (q.D * ux + q.E * uy);
  const double qc = q.F;
  const double disc = qb * qb - qa * qc;
  if (!(disc > 0) || qa == 0) return failure("line through the principal point misses the ellipse");
  const double qq = -(qb + std::copysign(std::sqrt(disc), qb));
  if (qq == 0) return failure("degenerate line/ellipse intersection");
  double s1 = qq / qa, s2 = qc / qq;
  if (s1 > s2) std::swap(s1, s2);
  // A1 = (s1 u, 1), A2 = (s2 u, 1). Eq. (13): the sphere-centre ray o_B makes
  // the same angle theta with O_cA1 and O_cA2, i.e. it bisects them:
  //   s_B = (s1 W2 + s2 W1) / (W1 + W2),  W_i = sqrt(1 + s_i^2),
  // and sin theta = |s_B - s1| / (W1 W_B) (the angle between O_cA1, O_c o_B).
  // (The printed eq. (14) does not satisfy eq. (13) on exact data; this is
  // the exact solution of eq. (13), free of the 0/0 of the paper's form on
  // the optical axis.)
  const double w1 = std::sqrt(1 + s1 * s1), w2 = std::sqrt(1 + s2 * s2);
  const double sb = (s1 * w2 + s2 * w1) / (w1 + w2);
  const double wb = std::sqrt(1 + sb * sb);
  const double sin_theta = (sb - s1) / (w1 * wb);
  if (!(sin_theta > 0 && sin_theta < 1)) return failure("cone half-angle out of range");
  const cv::Vec3d dir(sb * ux / wb, sb * uy / wb, 1 / wb);
  return finish(dir, radius_mm / sin_theta, sin_theta, cam);
}

SphereSolution solve_sphere_uncorrected(const Conic& conic_px, const CameraModel& cam, double radius_mm) {
  SphereSolution cone = solve_sphere_cone(conic_px, cam, radius_mm);
  if (!cone.ok) return cone;
  const cv::Point2d ce = conic_px.center();
  const cv::Point2d n = cam.normalized_from_pixel(ce);
  cv::Vec3d dir(n.x, n.y, 1.0);
  dir /= cv::norm(dir);
  SphereSolution s = finish(dir, cone.range_mm, std::sin(cone.half_angle_rad), cam);
  if (s.ok) s.center_px = ce;  // by definition; equal to the projection up to rounding
  return s;
}

SphereSolution solve_sphere_tangent(std::span<const cv::Point2d> edge_undist_px, const CameraModel& cam,
                                    double radius_mm, const cv::Vec3d& initial_mm) {
  if (!(radius_mm > 0) || !std::isfinite(radius_mm)) return failure("sphere radius must be positive");
  if (!valid_camera(cam)) return failure("invalid camera intrinsics");
  if (!(initial_mm[2] > radius_mm) || !std::isfinite(initial_mm[0]) || !std::isfinite(initial_mm[1]))
    return failure("initial position not in front of the camera");
  // Unit rays through the edge points. Every one is tangent to the sphere:
  // the distance from X to the ray, |X - (n.X) n|, equals R. Minimise the
  // geometric form sum (|X - (n.X) n| - R)^2 (residuals in mm at the sphere,
  // ~ range * pixel error / f, so uniform weighting matches pixel noise).
  std::vector<Eigen::Vector3d> rays;
  rays.reserve(edge_undist_px.size());
  for (const cv::Point2d& p : edge_undist_px) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    const cv::Point2d n = cam.normalized_from_pixel(p);
    rays.push_back(Eigen::Vector3d(n.x, n.y, 1.0).normalized());
  }
  if (rays.size() < 6) return failure("too few edge points for the tangent fit");

  Eigen::Vector3d X(initial_mm[0], initial_mm[1], initial_mm[2]);
  auto cost_at = [&](const Eigen::Vector3d& x) {
    double c = 0;
    for (const auto& n : rays) {
      const double r = (x - n.dot(x) * n).norm() - radius_mm;
      c += r * r;
    }
    return c;
  };
  double cost = cost_at(X);
  bool converged = false;
  for (int it = 0; it < 100; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (const auto& n : rays) {
      const Eigen::Vector3d p = X - n.dot(X) * n;  // perpendicular from the ray to X
      const double d = p.norm();
      if (!(d > 0)) continue;
      const Eigen::Vector3d j = p / d;  // d|p| / dX
      H.selfadjointView<Eigen::Lower>().rankUpdate(j);
      g += j * (d - radius_mm);
    }
    H = H.selfadjointView<Eigen::Lower>();
    const Eigen::Vector3d delta = -H.ldlt().solve(g);
    if (!delta.allFinite()) return failure("tangent fit: singular normal equations");
    // Converged when the full step would lower the cost by at most 1e-12 of
    // itself: near the minimum the decrease is (step / sigma)^2 / (n - 3) of
    // the cost, so X is then within ~1e-4 sigma of it. A test on the step's
    // length alone sits at the rounding floor on a partial arc (the range is
    // poorly held there, and rounding alone moves the step by 1e-11 of |X|):
    // -O1 and -O2 builds then disagreed on whether it converged.
    const double decrease = -g.dot(delta);
    if (delta.norm() <= 1e-11 * X.norm() || decrease <= 1e-12 * cost) {
      X += delta;
      converged = true;
      break;
    }
    // Backtracking keeps the iteration monotone from a poor start.
    double step = 1.0;
    Eigen::Vector3d cand = X + delta;
    double cand_cost = cost_at(cand);
    while (cand_cost > cost && step > 1e-6) {
      step *= 0.5;
      cand = X + step * delta;
      cand_cost = cost_at(cand);
    }
    if (cand_cost > cost) {
      // No descent along the Gauss-Newton direction: at the minimum to
      // rounding if the step is tiny, otherwise stuck.
      converged = delta.norm() <= 1e-8 * X.norm() || decrease <= 1e-10 * cost;
      break;
    }
    X = cand;
    cost = cand_cost;
  }
  if (!converged) return failure("tangent fit did not converge");
  if (!(X[2] > radius_mm)) return failure("tangent fit: sphere not in front of the camera");
  const double range = X.norm();
  return finish(cv::Vec3d(X[0] / range, X[1] / range, X[2] / range), range, radius_mm / range, cam);
}

SphereSolution solve_sphere(CenterMethod m, const Conic& conic_px, std::span<const cv::Point2d> edge_undist_px,
                            const CameraModel& cam, double radius_mm) {
  switch (m) {
    case CenterMethod::ellipse_centre: return solve_sphere_uncorrected(conic_px, cam, radius_mm);
    case CenterMethod::vieta: return solve_sphere_vieta(conic_px, cam, radius_mm);
    case CenterMethod::cone: return solve_sphere_cone(conic_px, cam, radius_mm);
    case CenterMethod::tangent: {
      const SphereSolution start = solve_sphere_cone(conic_px, cam, radius_mm);
      if (!start.ok) return failure("tangent: no start from the cone solution: " + start.reason);
      return solve_sphere_tangent(edge_undist_px, cam, radius_mm, start.position_mm);
    }
  }
  return failure("unknown centre method");
}

}  // namespace sphered
