#include "measure/uncertainty.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

namespace sphered {

namespace {

// (u, v, x, y, z) of the solution at these ellipse parameters; false if the
// solver rejects them.
bool solve_at(const EllipseParams& p, CenterMethod method, const CameraModel& cam, double radius_mm,
              Eigen::Matrix<double, 5, 1>& out) {
  const auto e = ellipse_from_params(p);
  if (!e) return false;
  const Conic c = conic_from_ellipse(*e);
  SphereSolution s;
  switch (method) {
    case CenterMethod::vieta: s = solve_sphere_vieta(c, cam, radius_mm); break;
    case CenterMethod::ellipse_centre: s = solve_sphere_uncorrected(c, cam, radius_mm); break;
    default: s = solve_sphere_cone(c, cam, radius_mm); break;
  }
  if (!s.ok) return false;
  out << s.center_px.x, s.center_px.y, s.position_mm[0], s.position_mm[1], s.position_mm[2];
  return true;
}

}  // namespace

SphereSigma propagate_sphere_sigma(const Ellipse& ellipse, const std::array<double, 25>& cov, CenterMethod method,
                                   const CameraModel& cam, double radius_mm) {
  SphereSigma out;
  const Eigen::Map<const Eigen::Matrix<double, 5, 5, Eigen::RowMajor>> C(cov.data());
  if (!C.allFinite() || !(C.trace() > 0)) return out;
  const EllipseParams p0 = ellipse_params(ellipse);
  // Steps well inside the linear range of the solvers (the parameters are px)
  // and far above rounding of ~1e-13 relative.
  const double h = 1e-3;
  Eigen::Matrix<double, 5, 5> J;
  for (int k = 0; k < 5; ++k) {
    EllipseParams up = p0, dn = p0;
    up[static_cast<std::size_t>(k)] += h;
    dn[static_cast<std::size_t>(k)] -= h;
    Eigen::Matrix<double, 5, 1> yu, yd;
    if (!solve_at(up, method, cam, radius_mm, yu) || !solve_at(dn, method, cam, radius_mm, yd)) return out;
    J.col(k) = (yu - yd) / (2 * h);
  }
  const Eigen::Matrix<double, 5, 5> S = J * C * J.transpose();
  if (!S.allFinite()) return out;
  out.sigma_px = {std::sqrt(std::max(0.0, S(0, 0))), std::sqrt(std::max(0.0, S(1, 1)))};
  out.sigma_mm = {std::sqrt(std::max(0.0, S(2, 2))), std::sqrt(std::max(0.0, S(3, 3))),
                  std::sqrt(std::max(0.0, S(4, 4)))};
  out.sigma_3d_mm = std::sqrt(std::max(0.0, S(2, 2) + S(3, 3) + S(4, 4)));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.cov_mm(i, j) = 0.5 * (S(2 + i, 2 + j) + S(2 + j, 2 + i));
  out.ok = true;
  return out;
}

namespace {

// u, v, x, y, z sigmas of a 3D covariance C at X: u = fx x / z + cx, v = fy y / z + cy.
SphereSigma sigma_from_cov(const Eigen::Matrix3d& C, const Eigen::Vector3d& X, const CameraModel& cam) {
  SphereSigma out;
  if (!C.allFinite()) return out;
  Eigen::Matrix<double, 2, 3> P;
  P << cam.fx / X[2], 0, -cam.fx * X[0] / (X[2] * X[2]), 0, cam.fy / X[2], -cam.fy * X[1] / (X[2] * X[2]);
  const Eigen::Matrix2d Cp = P * C * P.transpose();
  out.sigma_px = {std::sqrt(std::max(0.0, Cp(0, 0))), std::sqrt(std::max(0.0, Cp(1, 1)))};
  out.sigma_mm = {std::sqrt(std::max(0.0, C(0, 0))), std::sqrt(std::max(0.0, C(1, 1))),
                  std::sqrt(std::max(0.0, C(2, 2)))};
  out.sigma_3d_mm = std::sqrt(std::max(0.0, C.trace()));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.cov_mm(i, j) = 0.5 * (C(i, j) + C(j, i));
  out.ok = out.sigma_3d_mm > 0;
  return out;
}

Eigen::Matrix3d to_eigen(const cv::Matx33d& m) {
  Eigen::Matrix3d e;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) e(i, j) = m(i, j);
  return e;
}

}  // namespace

ModelAgreement check_model_agreement(const cv::Vec3d& primary_mm, const SphereSigma& primary, const cv::Vec3d& check_mm,
                                     const SphereSigma& check, const CameraModel& cam) {
  ModelAgreement out;
  if (!primary.ok || !check.ok) return out;
  const Eigen::Vector3d X(primary_mm[0], primary_mm[1], primary_mm[2]);
  const Eigen::Vector3d d(check_mm[0] - primary_mm[0], check_mm[1] - primary_mm[1], check_mm[2] - primary_mm[2]);
  const Eigen::Matrix3d Cp = to_eigen(primary.cov_mm);
  const Eigen::LDLT<Eigen::Matrix3d> S(Cp + to_eigen(check.cov_mm));
  if (S.info() != Eigen::Success || !S.isPositive()) return out;
  out.chi2 = d.dot(S.solve(d));
  if (!std::isfinite(out.chi2)) return out;
  out.distance_mm = d.norm();
  const double w = out.chi2 > kModelAgreementChi2 ? 1.0 - kModelAgreementChi2 / out.chi2 : 0.0;
  out.widened = sigma_from_cov(Cp + w * d * d.transpose(), X, cam);
  out.ok = out.widened.ok;
  return out;
}

SphereSigma tangent_sphere_sigma(std::span<const cv::Point2d> edge_undist_px, const CameraModel& cam, double radius_mm,
                                 const cv::Vec3d& X_mm, double corr_points) {
  SphereSigma out;
  const Eigen::Vector3d X(X_mm[0], X_mm[1], X_mm[2]);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double ss = 0;
  int n = 0;
  for (const cv::Point2d& p : edge_undist_px) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
    const cv::Point2d q = cam.normalized_from_pixel(p);
    const Eigen::Vector3d r = Eigen::Vector3d(q.x, q.y, 1.0).normalized();
    const Eigen::Vector3d perp = X - r.dot(X) * r;
    const double d = perp.norm();
    if (!(d > 0)) continue;
    const Eigen::Vector3d j = perp / d;
    H += j * j.transpose();
    ss += (d - radius_mm) * (d - radius_mm);
    ++n;
  }
  if (n <= 3) return out;
  const Eigen::Matrix3d C = (ss / (n - 3)) * std::max(1.0, corr_points) * H.inverse();
  return sigma_from_cov(C, X, cam);
}

SphereSigma cover_sigma(const SphereSigma& a, const SphereSigma& b, const cv::Vec3d& X_mm, const CameraModel& cam) {
  if (!a.ok) return b;
  if (!b.ok) return a;
  // Where the cover cannot be formed (a degenerate a): the larger of the two.
  const SphereSigma& larger = a.sigma_3d_mm >= b.sigma_3d_mm ? a : b;
  const Eigen::Matrix3d A = to_eigen(a.cov_mm), B = to_eigen(b.cov_mm);
  const Eigen::LLT<Eigen::Matrix3d> llt(A);
  if (llt.info() != Eigen::Success) return larger;
  const Eigen::Matrix3d L = llt.matrixL();
  const Eigen::Matrix3d Li = L.inverse();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(Li * B * Li.transpose());
  if (es.info() != Eigen::Success) return larger;
  const Eigen::Vector3d lam = es.eigenvalues().cwiseMax(1.0);
  const Eigen::Matrix3d C = L * es.eigenvectors() * lam.asDiagonal() * es.eigenvectors().transpose() * L.transpose();
  SphereSigma out = sigma_from_cov(C, Eigen::Vector3d(X_mm[0], X_mm[1], X_mm[2]), cam);
  return out.ok ? out : larger;
}

}  // namespace sphered
