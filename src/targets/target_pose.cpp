#include "targets/target_pose.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <tuple>

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace sphered {

namespace {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

Vec3 E(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }
Mat3 E(const cv::Matx33d& m) {
  Mat3 o;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) o(i, j) = m(i, j);
  return o;
}
cv::Vec3d C(const Vec3& v) { return {v[0], v[1], v[2]}; }

Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

PoseFit fit_pose(std::span<const cv::Vec3d> nominal, std::span<const cv::Vec3d> measured,
                 std::span<const cv::Matx33d> cov, double geometry_sigma_mm) {
  PoseFit out;
  const std::size_t n = nominal.size();
  if (n < 3 || measured.size() != n || cov.size() != n) {
    out.reason = "fewer than 3 spheres";
    return out;
  }
  std::vector<Mat3> W(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Mat3 Ck = E(cov[k]) + geometry_sigma_mm * geometry_sigma_mm * Mat3::Identity();
    Eigen::LDLT<Mat3> ldlt(Ck);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || !(Ck.determinant() > 0) || !Ck.allFinite()) {
      out.reason = "a sphere's covariance is not positive definite";
      return out;
    }
    W[k] = ldlt.solve(Mat3::Identity());
  }
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (std::size_t k = 0; k < n; ++k) {
    src.col(static_cast<Eigen::Index>(k)) = E(nominal[k]);
    dst.col(static_cast<Eigen::Index>(k)) = E(measured[k]);
  }
  // The closed form: exact for exact data, within the noise otherwise; the
  // weighted refinement then needs two or three Gauss-Newton steps.
  const Eigen::Matrix4d T0 = Eigen::umeyama(src, dst, false);
  Mat3 R = T0.topLeftCorner<3, 3>();
  Vec3 t = T0.topRightCorner<3, 1>();
  if (!R.allFinite() || !t.allFinite()) {
    out.reason = "no closed-form pose (degenerate geometry)";
    return out;
  }
  Mat6 H;
  for (int it = 0; it < 20; ++it) {
    H.setZero();
    Vec6 g = Vec6::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      const Vec3 RP = R * src.col(static_cast<Eigen::Index>(k));
      const Vec3 e = RP + t - dst.col(static_cast<Eigen::Index>(k));
      Eigen::Matrix<double, 3, 6> J;
      J.leftCols<3>() = -skew(RP);
      J.rightCols<3>() = Mat3::Identity();
      H += J.transpose() * W[k] * J;
      g += J.transpose() * W[k] * e;
    }
    Eigen::FullPivLU<Mat6> lu(H);
    if (lu.rank() < 6) {
      out.reason = "the spheres do not fix all six degrees of freedom (on one line)";
      return out;
    }
    const Vec6 d = -lu.solve(g);
    const Vec3 w = d.head<3>();
    const double angle = w.norm();
    if (angle > 0) R = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() * R;
    t += d.tail<3>();
    out.iterations = it + 1;
    if (angle < 1e-13 && d.tail<3>().norm() < 1e-10) break;
  }
  // Re-orthonormalise (accumulated products drift by ~1e-16 a step).
  Eigen::JacobiSVD<Mat3> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  R = svd.matrixU() * svd.matrixV().transpose();
  // Normal matrix at the final pose, and the residuals.
  H.setZero();
  out.chi2 = 0;
  out.residual_mm.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Vec3 RP = R * src.col(static_cast<Eigen::Index>(k));
    const Vec3 e = RP + t - dst.col(static_cast<Eigen::Index>(k));
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>() = -skew(RP);
    J.rightCols<3>() = Mat3::Identity();
    H += J.transpose() * W[k] * J;
    out.chi2 += e.dot(W[k] * e);
    out.residual_mm[k] = C(-e);
  }
  const Mat6 P = H.ldlt().solve(Mat6::Identity());
  if (!P.allFinite()) {
    out.reason = "singular pose covariance";
    return out;
  }
  for (int i = 0; i < 3; ++i) {
    out.pose.translation_mm[i] = t[i];
    for (int j = 0; j < 3; ++j) out.pose.rotation(i, j) = R(i, j);
  }
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) out.pose.covariance(i, j) = 0.5 * (P(i, j) + P(j, i));
  out.ok = true;
  return out;
}

std::pair<double, double> scale_error_ppm(const TargetSpec& target, std::span<const int> index,
                                          std::span<const MeasuredSphere> spheres) {
  double sw = 0, swe = 0;
  for (std::size_t a = 0; a < index.size(); ++a) {
    if (index[a] < 0) continue;
    for (std::size_t b = a + 1; b < index.size(); ++b) {
      if (index[b] < 0) continue;
      const MeasuredSphere& A = spheres[static_cast<std::size_t>(index[a])];
      const MeasuredSphere& B = spheres[static_cast<std::size_t>(index[b])];
      const double D = cv::norm(target.spheres_mm[a] - target.spheres_mm[b]);
      const double d = cv::norm(A.position_mm - B.position_mm);
      const double s = distance_sigma_mm(A, B, target.geometry_sigma_mm) / D;
      // A pair without any sigma (no covariance, geometry sigma 0) is weighted
      // by its length alone.
      const double w = s > 0 ? 1 / (s * s) : D * D * 1e12;
      sw += w;
      swe += w * (d - D) / D;
    }
  }
  if (!(sw > 0)) return {kNaN, kNaN};
  return {1e6 * swe / sw, 1e6 / std::sqrt(sw)};
}

namespace {

// The matched spheres a pose can use, the target's tolerances, and the
// weighted fit of any subset of them.
struct PoseProblem {
  const TargetSpec& target;
  const TargetMatch& match;
  std::span<const MeasuredSphere> spheres;
  double g2 = 0, k2 = 0;  // geometry variance (mm^2), outlier threshold (sigma^2)

  const MeasuredSphere& measured(std::size_t k) const { return spheres[static_cast<std::size_t>(match.index[k])]; }
  PoseFit fit_of(const std::vector<int>& ks) const {
    std::vector<cv::Vec3d> P, Q;
    std::vector<cv::Matx33d> Cv;
    for (int k : ks) {
      const MeasuredSphere& m = measured(static_cast<std::size_t>(k));
      P.push_back(target.spheres_mm[static_cast<std::size_t>(k)]);
      Q.push_back(m.position_mm);
      Cv.push_back(*m.cov);
    }
    return fit_pose(P, Q, Cv, target.geometry_sigma_mm);
  }
  // Squared normalised distance of sphere k from where the pose `o` (fitted
  // without it) puts it: its own covariance, the geometry's and the pose's.
  double held_out_d2(const PoseFit& o, std::size_t k) const {
    const Mat3 R = E(o.pose.rotation);
    const Vec3 RP = R * E(target.spheres_mm[k]);
    const Vec3 e = E(measured(k).position_mm) - (RP + E(o.pose.translation_mm));
    Eigen::Matrix<double, 3, 6> J;
    J.leftCols<3>() = -skew(RP);
    J.rightCols<3>() = Mat3::Identity();
    Mat6 Pc;
    for (int a = 0; a < 6; ++a)
      for (int b = 0; b < 6; ++b) Pc(a, b) = o.pose.covariance(a, b);
    const Mat3 S = E(*measured(k).cov) + g2 * Mat3::Identity() + J * Pc * J.transpose();
    return e.dot(S.ldlt().solve(e));
  }
};

// What makes a pose impossible before any fit; "" when one can be tried.
std::string no_pose_reason(const TargetSpec& target, const TargetMatch& match, std::span<const MeasuredSphere> spheres,
                           TargetResult& r) {
  if (match.matched == 0) return "not in view (fewer than 2 spheres match its distances)";
  if (match.matched == 2) {
    if (match.distance_only)
      std::tie(r.scale_error_ppm, r.scale_sigma_ppm) = scale_error_ppm(target, match.index, spheres);
    return match.distance_only ? "2 spheres in view: a distance, no pose (and no identities: which end is which)"
                               : "2 spheres in view, and their distance matches more than one of the target's";
  }
  if (match.ambiguous) return "ambiguous: the measured spheres match this target's distances in more than one way";
  return {};
}

// Leave-one-out test while a pose from the others remains possible: the
// sphere furthest (in its own sigma) from the pose of the others goes when it
// exceeds outlier_sigma, and the rest are fitted again.
PoseFit leave_outliers_out(const PoseProblem& pb, std::vector<int>& use, TargetResult& r,
                           std::vector<std::string>& left_out) {
  PoseFit fit = pb.fit_of(use);
  while (fit.ok && use.size() >= 4) {
    double worst = -1;
    std::size_t worst_i = 0;
    for (std::size_t i = 0; i < use.size(); ++i) {
      std::vector<int> others = use;
      others.erase(others.begin() + static_cast<std::ptrdiff_t>(i));
      const PoseFit o = pb.fit_of(others);
      if (!o.ok) continue;
      const std::size_t k = static_cast<std::size_t>(use[i]);
      const double d2 = pb.held_out_d2(o, k);
      r.spheres[k].residual_sigma = std::sqrt(d2);
      if (d2 > worst) worst = d2, worst_i = i;
    }
    if (!(worst > pb.k2)) break;
    const std::size_t k = static_cast<std::size_t>(use[worst_i]);
    r.spheres[k].outlier = true;
    char buf[96];
    std::snprintf(buf, sizeof buf, "sphere %zu moved or damaged (%.1f sigma off the others)", k, std::sqrt(worst));
    left_out.emplace_back(buf);
    use.erase(use.begin() + static_cast<std::ptrdiff_t>(worst_i));
    fit = pb.fit_of(use);
  }
  return fit;
}

// Per-sphere residuals against the final pose (outliers keep theirs too), the
// RMS, and the scale check from the spheres used.
void record_residuals(const PoseProblem& pb, const PoseFit& fit, const std::vector<int>& use, TargetResult& r) {
  const std::size_t n = pb.target.spheres_mm.size();
  double ss = 0;
  for (std::size_t i = 0; i < use.size(); ++i) {
    const std::size_t k = static_cast<std::size_t>(use[i]);
    TargetSphereMatch& s = r.spheres[k];
    s.used = true;
    s.residual_mm = fit.residual_mm[i];
    ss += fit.residual_mm[i].dot(fit.residual_mm[i]);
    if (use.size() == 3) {
      // No leave-one-out with 3: the full fit's normalised residual.
      const Vec3 e = E(fit.residual_mm[i]);
      const Mat3 S = E(*pb.measured(k).cov) + pb.g2 * Mat3::Identity();
      s.residual_sigma = std::sqrt(e.dot(S.ldlt().solve(e)));
    }
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (!r.spheres[k].outlier) continue;
    r.spheres[k].residual_mm =
        pb.measured(k).position_mm - (fit.pose.rotation * pb.target.spheres_mm[k] + fit.pose.translation_mm);
  }
  r.rms_mm = std::sqrt(ss / static_cast<double>(use.size()));
  std::vector<int> used_index(n, -1);
  for (int k : use) used_index[static_cast<std::size_t>(k)] = pb.match.index[static_cast<std::size_t>(k)];
  std::tie(r.scale_error_ppm, r.scale_sigma_ppm) = scale_error_ppm(pb.target, used_index, pb.spheres);
}

}  // namespace

TargetResult solve_target(const TargetSpec& target, const TargetMatch& match, std::span<const MeasuredSphere> spheres) {
  TargetResult r;
  r.name = target.name;
  const std::size_t n = target.spheres_mm.size();
  r.spheres.resize(n);
  r.spheres_matched = match.matched;
  if (match.matched >= 3 && !match.ambiguous)
    for (std::size_t k = 0; k < n; ++k)
      if (match.index[k] >= 0) r.spheres[k].id = spheres[static_cast<std::size_t>(match.index[k])].id;
  if (r.reason = no_pose_reason(target, match, spheres, r); !r.reason.empty()) return r;
  // The scale check needs distances, not a pose: from every matched sphere
  // until a pose says which ones to leave out.
  std::tie(r.scale_error_ppm, r.scale_sigma_ppm) = scale_error_ppm(target, match.index, spheres);
  // Spheres without an uncertainty cannot be weighted, and a pose whose
  // covariance leaves one out would be reported more certain than it is.
  std::vector<int> use;
  int no_cov = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const int j = match.index[k];
    if (j < 0) continue;
    if (spheres[static_cast<std::size_t>(j)].cov)
      use.push_back(static_cast<int>(k));
    else
      ++no_cov;
  }
  if (use.size() < 3) {
    r.reason = std::to_string(match.matched) + " spheres matched, but " + std::to_string(no_cov) +
               " have no uncertainty (sigma): a pose needs 3 with a covariance to be weighted and to report its own "
               "uncertainty";
    return r;
  }
  const PoseProblem pb{target, match, spheres, target.geometry_sigma_mm * target.geometry_sigma_mm,
                       target.outlier_sigma * target.outlier_sigma};
  std::vector<std::string> left_out;
  const PoseFit fit = leave_outliers_out(pb, use, r, left_out);
  if (!fit.ok) {
    r.reason = fit.reason;
    return r;
  }
  r.pose = fit.pose;
  r.chi2 = fit.chi2;
  r.spheres_used = static_cast<int>(use.size());
  record_residuals(pb, fit, use, r);
  // With 3 spheres (3 degrees of freedom left) a moved sphere shows only in
  // the fit as a whole.
  if (use.size() == 3 && fit.chi2 > pb.k2) {
    // The geometry is inconsistent: no calibration signal in its distances.
    r.scale_error_ppm = r.scale_sigma_ppm = std::numeric_limits<double>::quiet_NaN();
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "residual %.1f sigma: a sphere moved or was damaged, and with 3 spheres in the pose it cannot be "
                  "told which",
                  std::sqrt(fit.chi2));
    r.reason = buf;
    return r;
  }
  r.valid = true;
  for (const auto& s : left_out) r.reason += (r.reason.empty() ? "" : "; ") + s;
  if (no_cov > 0)
    r.reason +=
        (r.reason.empty() ? "" : "; ") + std::to_string(no_cov) + " matched sphere(s) without uncertainty left out";
  return r;
}

}  // namespace sphered
