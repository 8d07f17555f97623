#include "registration/solver.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace sphered::registration {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

using Mat9 = Eigen::Matrix<double, 9, 9>;
using Vec9 = Eigen::Matrix<double, 9, 1>;

std::string fmt3(const Eigen::Vector3d& v, int prec = 2) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(prec);
  o << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return o.str();
}

std::string fmt(double v, int prec = 2) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(prec);
  o << v;
  return o.str();
}

Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

// Chi-square quantile (Wilson-Hilferty), good to ~1 % for dof >= 3.
double chi2_quantile(int dof, double z) {
  const double k = dof;
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

// The flange orientations' spread: right singular vectors of the stacked
// (R_i - mean R). A flange-frame direction v with R_i v the same for every
// pose is the axis every rotation was about: along it the sphere offset and
// the translation trade off exactly (R_i (p + s v) + t_i = R_i p + t_i + s a).
struct RotationSpread {
  Eigen::Vector3d rms_deg;  // largest first
  Eigen::Vector3d weakest_base_axis;
};

RotationSpread rotation_spread(std::span<const Observation> obs) {
  Eigen::Matrix3d mean = Eigen::Matrix3d::Zero();
  for (const auto& o : obs) mean += o.flange.R;
  mean /= static_cast<double>(obs.size());
  const Eigen::Matrix3d Rm = nearest_rotation(mean);
  Eigen::MatrixXd D(3 * obs.size(), 3);
  for (std::size_t i = 0; i < obs.size(); ++i)
    D.block<3, 3>(3 * i, 0) = Rm.transpose() * obs[i].flange.R - Eigen::Matrix3d::Identity();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(D, Eigen::ComputeThinV);
  RotationSpread s;
  for (int k = 0; k < 3; ++k) {
    // |(R - I) v| = 2 sin(theta / 2) for v perpendicular to the axis of R.
    const double chord = svd.singularValues()(k) / std::sqrt(static_cast<double>(obs.size()));
    s.rms_deg(k) = 2.0 * std::asin(std::min(1.0, chord / 2.0)) / kDeg;
  }
  s.weakest_base_axis = (Rm * svd.matrixV().col(2)).normalized();
  return s;
}

Eigen::Vector3d position_spread(std::span<const Observation> obs) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& o : obs) mean += o.sphere_cam_mm;
  mean /= static_cast<double>(obs.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& o : obs) C += (o.sphere_cam_mm - mean) * (o.sphere_cam_mm - mean).transpose();
  C /= static_cast<double>(obs.size());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d ev = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return Eigen::Vector3d(ev(2), ev(1), ev(0));
}

// Linear start: R relaxed to a general 3x3 matrix M; M c_i + t - R_i p = t_i
// is linear in (vec M, t, p). Then M is projected onto SO(3) and t, p are
// solved again with R fixed.
void linear_start(std::span<const Observation> obs, Eigen::Matrix3d& R, Eigen::Vector3d& t, Eigen::Vector3d& p) {
  const auto n = static_cast<Eigen::Index>(obs.size());
  // Positions are centred and scaled to O(1) so the columns of A are comparable.
  Eigen::Vector3d cm = Eigen::Vector3d::Zero();
  for (const auto& o : obs) cm += o.sphere_cam_mm;
  cm /= static_cast<double>(n);
  double scale = 0;
  for (const auto& o : obs) scale += (o.sphere_cam_mm - cm).squaredNorm();
  scale = std::sqrt(scale / static_cast<double>(n)) + 1e-9;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * n, 15);
  Eigen::VectorXd b(3 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& o = obs[static_cast<std::size_t>(i)];
    const Eigen::Vector3d c = (o.sphere_cam_mm - cm) / scale;
    for (int r = 0; r < 3; ++r) {
      // (M c)_r = sum_k M(r, k) c_k; vec M column-major: M(r, k) at 3k + r.
      for (int k = 0; k < 3; ++k) A(3 * i + r, 3 * k + r) = c(k);
      A(3 * i + r, 9 + r) = 1.0 / scale;
    }
    A.block<3, 3>(3 * i, 12) = -o.flange.R / scale;
    b.segment<3>(3 * i) = o.flange.t_mm / scale;
  }
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  Eigen::Matrix3d M;
  for (int k = 0; k < 3; ++k)
    for (int r = 0; r < 3; ++r) M(r, k) = x(3 * k + r);
  R = nearest_rotation(M);
  // With R fixed: t - R_i p = t_i - R c_i.
  Eigen::MatrixXd B(3 * n, 6);
  Eigen::VectorXd d(3 * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto& o = obs[static_cast<std::size_t>(i)];
    B.block<3, 3>(3 * i, 0).setIdentity();
    B.block<3, 3>(3 * i, 3) = -o.flange.R;
    d.segment<3>(3 * i) = o.flange.t_mm - R * o.sphere_cam_mm;
  }
  const Eigen::VectorXd y = B.colPivHouseholderQr().solve(d);
  t = y.head<3>();
  p = y.tail<3>();
}

}  // namespace

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Eigen::Matrix3d residual_covariance(const Observation& o, const Eigen::Matrix3d& R, const Eigen::Vector3d& p,
                                    const RobotNoise& robot) {
  const double st = robot.translation_mm, sr = robot.rotation_deg * kDeg;
  // Robot rotation error about the flange's own axes moves R_i p by R_i (dtheta x p).
  const Eigen::Matrix3d Sp = skew(p);
  return R * o.sphere_cov_mm2 * R.transpose() + st * st * Eigen::Matrix3d::Identity() +
         sr * sr * o.flange.R * Sp * Sp.transpose() * o.flange.R.transpose();
}

namespace {

// Bad input the solver cannot work with: a clear InputError before any maths.
void check_observations(std::span<const Observation> obs, const SolveOptions& opt) {
  const int n = static_cast<int>(obs.size());
  if (n < opt.min_poses)
    throw InputError("too few poses: " + std::to_string(n) + " usable, at least " + std::to_string(opt.min_poses) +
                     " needed (15-30 recommended, see docs/registration.md)");
  for (const auto& o : obs) {
    if (!o.sphere_cam_mm.allFinite() || !o.sphere_cov_mm2.allFinite() || !o.flange.R.allFinite() ||
        !o.flange.t_mm.allFinite())
      throw InputError("pose " + o.label + ": non-finite pose or measurement");
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(o.sphere_cov_mm2);
    if (es.eigenvalues().minCoeff() < 0)
      throw InputError("pose " + o.label + ": the measurement covariance is not positive semi-definite");
  }
}

// A pose set that cannot determine every unknown is refused with what to do
// about it; the spread is recorded in the solution either way.
RotationSpread check_spread(std::span<const Observation> obs, const SolveOptions& opt, Solution& s) {
  const RotationSpread rs = rotation_spread(obs);
  s.spread.rotation_rms_deg = rs.rms_deg;
  s.spread.weakest_rotation_axis_base = rs.weakest_base_axis;
  s.spread.position_sd_mm = position_spread(obs);
  if (rs.rms_deg(0) < opt.min_rotation_spread_deg)
    throw InputError("degenerate poses: the flange orientation hardly changes (RMS rotation " + fmt(rs.rms_deg(0)) +
                     " deg, at least " + fmt(opt.min_rotation_spread_deg, 0) +
                     " deg needed): the sphere's offset on the flange cannot be solved; tilt the flange by 20-30 deg "
                     "about two different axes");
  if (rs.rms_deg(2) < opt.min_rotation_spread_deg)
    throw InputError("degenerate poses: all flange rotations are about one axis (base direction " +
                     fmt3(rs.weakest_base_axis, 3) + "; RMS rotation about the weakest axis " + fmt(rs.rms_deg(2)) +
                     " deg, at least " + fmt(opt.min_rotation_spread_deg, 0) +
                     " deg needed): the sphere offset along that axis trades off against the translation; add poses "
                     "tilted about a second axis");
  if (s.spread.position_sd_mm(1) < opt.min_position_spread_mm)
    throw InputError("degenerate poses: the sphere positions lie (nearly) on one line (spread " +
                     fmt3(s.spread.position_sd_mm, 1) + " mm along the principal axes, the second at least " +
                     fmt(opt.min_position_spread_mm, 0) +
                     " mm needed): the rotation about that line cannot be solved; move the flange over the whole "
                     "measured volume");
  return rs;
}

// The unknowns (base_R_cam, base_t_cam, the sphere's offset p on the flange)
// and what each pose says about them: r_i = R x_i + t - F_i p - f_i = 0.
struct Problem {
  std::span<const Observation> obs;
  const SolveOptions& opt;
  Eigen::Matrix3d R;
  Eigen::Vector3d t, p;
  std::vector<Eigen::Matrix3d> info;  // inverse residual covariance per pose
  std::vector<bool> out;              // outlier poses (left out)

  Problem(std::span<const Observation> o, const SolveOptions& op)
      : obs(o), opt(op), info(o.size()), out(o.size(), false) {
    linear_start(obs, R, t, p);
  }
  int n() const { return static_cast<int>(obs.size()); }
  Eigen::Vector3d residual(std::size_t i) const {
    const auto& o = obs[i];
    return R * o.sphere_cam_mm + t - o.flange.R * p - o.flange.t_mm;
  }
  double normalised(std::size_t i) const {
    const Eigen::Vector3d r = residual(i);
    return std::sqrt(r.dot(info[i] * r));
  }
  // d r_i / d(rotation increment, t, p).
  Eigen::Matrix<double, 3, 9> jacobian(std::size_t i) const {
    Eigen::Matrix<double, 3, 9> J;
    J.block<3, 3>(0, 0) = -skew(R * obs[i].sphere_cam_mm);
    J.block<3, 3>(0, 3).setIdentity();
    J.block<3, 3>(0, 6) = -obs[i].flange.R;
    return J;
  }
  void update_info() {
    for (std::size_t i = 0; i < obs.size(); ++i) info[i] = residual_covariance(obs[i], R, p, opt.robot).inverse();
  }
  // Robust scale: how much larger the residuals are than the stated noise,
  // from the median normalised residual (chi2(3) median 2.366), never below 1.
  // It keeps the Huber weights and the outlier test meaningful when the robot
  // is noisier than stated (otherwise every pose would look like an outlier).
  double robust_scale() const {
    std::vector<double> m2;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const double m = normalised(i);
      m2.push_back(m * m);
    }
    std::nth_element(m2.begin(), m2.begin() + n() / 2, m2.end());
    return std::max(1.0, std::sqrt(m2[static_cast<std::size_t>(n() / 2)] / 2.366));
  }
  // One Gauss-Newton run to convergence over the inliers (Huber weights when
  // `huber`); returns the iterations and the last robust scale.
  int gauss_newton(bool huber, double& scale) {
    int it = 0;
    for (; it < opt.max_iterations; ++it) {
      update_info();
      scale = robust_scale();
      Mat9 H = Mat9::Zero();
      Vec9 g = Vec9::Zero();
      for (std::size_t i = 0; i < obs.size(); ++i) {
        if (out[i]) continue;
        const Eigen::Vector3d r = residual(i);
        const double m = std::sqrt(r.dot(info[i] * r));
        const double w = huber && m > opt.huber_k * scale ? opt.huber_k * scale / m : 1.0;
        const Eigen::Matrix<double, 3, 9> J = jacobian(i);
        const Eigen::Matrix<double, 9, 3> JtW = w * J.transpose() * info[i];
        H.noalias() += JtW * J;
        g.noalias() += JtW * r;
      }
      const Vec9 d = -H.ldlt().solve(g);
      R = exp_so3(d.head<3>()) * R;
      t += d.segment<3>(3);
      p += d.tail<3>();
      if (d.head<3>().norm() < 1e-12 && d.tail<6>().norm() < 1e-9) break;
    }
    return it;
  }
  // Rounds: Gauss-Newton with Huber weights to convergence, then the poses
  // above outlier_sigma are left out and the rest solved again, until the
  // outlier set is stable. Later rounds have unit weights for every inlier,
  // so the covariance is the plain weighted least squares one.
  int solve_with_outliers(double& scale) {
    int total = 0;
    for (int round = 0; round < 10; ++round) {
      total += gauss_newton(round == 0, scale);
      bool changed = false;
      scale = robust_scale();
      for (std::size_t i = 0; i < obs.size(); ++i) {
        const bool o = normalised(i) > opt.outlier_sigma * scale;
        if (o != out[i]) changed = true;
        out[i] = o;
      }
      const int inl = static_cast<int>(std::count(out.begin(), out.end(), false));
      if (inl < opt.min_poses)
        throw InputError("only " + std::to_string(inl) + " of " + std::to_string(n()) +
                         " poses agree with each other (the rest are outliers above " + fmt(opt.outlier_sigma, 1) +
                         " sigma): check that the pose file and the measurements belong together and that the robot "
                         "noise (--robot-sigma-mm, --robot-sigma-deg) is stated realistically");
      if (!changed && round > 0) break;
    }
    return total;
  }
};

// Covariance from the inliers with unit weights at the solution, the
// per-pose residuals, and the variance factor's scaling when the stated noise
// is too small.
void final_pass(Problem& pb, double scale, Solution& s) {
  pb.update_info();
  Mat9 H = Mat9::Zero();
  s.chi2 = 0;
  double sum_sq = 0;
  s.residuals.resize(pb.obs.size());
  for (std::size_t i = 0; i < pb.obs.size(); ++i) {
    PoseResidual& pr = s.residuals[i];
    pr.label = pb.obs[i].label;
    pr.residual_mm = pb.residual(i);
    pr.norm_mm = pr.residual_mm.norm();
    pr.normalised = pb.normalised(i);
    pr.outlier = pb.out[i];
    if (pb.out[i]) continue;
    const Eigen::Matrix<double, 3, 9> J = pb.jacobian(i);
    const Eigen::Matrix<double, 9, 3> JtW = J.transpose() * pb.info[i];
    H.noalias() += JtW * J;
    s.chi2 += pr.normalised * pr.normalised;
    sum_sq += pr.norm_mm * pr.norm_mm;
    ++s.poses_used;
  }
  s.R = pb.R;
  s.t_mm = pb.t;
  s.flange_offset_mm = pb.p;
  s.robust_scale = scale;
  s.dof = 3 * s.poses_used - 9;
  s.rms_mm = std::sqrt(sum_sq / s.poses_used);
  s.variance_factor = s.dof > 0 ? s.chi2 / s.dof : 1.0;
  s.covariance = H.ldlt().solve(Mat9::Identity());
  // The stated noise is a model; when the residuals are significantly larger
  // (chi2 above its 99 % quantile) the covariance is scaled up by the variance
  // factor rather than reported too small. Never scaled down.
  if (s.dof > 0 && s.chi2 > chi2_quantile(s.dof, 2.326)) {
    s.covariance *= s.variance_factor;
    s.covariance_scaled = true;
    s.warnings.push_back(
        "residuals are " + fmt(std::sqrt(s.variance_factor)) +
        "x larger than the stated camera and robot noise: the uncertainty is scaled up by that; "
        "state the robot's accuracy (--robot-sigma-mm / --robot-sigma-deg) or look for a loose sphere");
  }
  for (int k = 0; k < 3; ++k) {
    s.sigma_rotation_deg(k) = std::sqrt(s.covariance(k, k)) / kDeg;
    s.sigma_translation_mm(k) = std::sqrt(s.covariance(3 + k, 3 + k));
    s.sigma_offset_mm(k) = std::sqrt(s.covariance(6 + k, 6 + k));
  }
  const int outliers = pb.n() - s.poses_used;
  if (outliers > 0)
    s.warnings.push_back(
        std::to_string(outliers) + " outlier pose(s) left out (normalised residual above " +
        fmt(pb.opt.outlier_sigma * scale, 1) +
        (scale > 1 ? " = " + fmt(pb.opt.outlier_sigma, 1) + " x the residuals' robust scale " + fmt(scale) : "") + ")");
}

// Advice: the uncertainty falls like 1/sqrt(poses); the spread sets the constant.
void pose_advice(const RotationSpread& rs, Solution& s) {
  auto& adv = s.spread.advice;
  if (s.poses_used < 15)
    adv.push_back(
        "use 15-30 poses (now " + std::to_string(s.poses_used) +
        "): the uncertainty falls about as 1/sqrt(poses), and outliers are found reliably only with spare poses");
  if (rs.rms_deg(2) < 15)
    adv.push_back("tilt the flange more about base axis " + fmt3(rs.weakest_base_axis, 2) + " (RMS " +
                  fmt(rs.rms_deg(2), 1) +
                  " deg now; 15-30 deg recommended): it determines the sphere offset along that axis");
  if (rs.rms_deg(1) < 15)
    adv.push_back(
        "rotate the flange about at least two clearly different axes by 15-30 deg (RMS about the second axis " +
        fmt(rs.rms_deg(1), 1) + " deg now)");
  if (s.spread.position_sd_mm(2) < 0.25 * s.spread.position_sd_mm(0))
    adv.push_back("spread the sphere positions in depth as well (sd " + fmt3(s.spread.position_sd_mm, 1) +
                  " mm along the principal axes): a flat pose set leaves the rotation about its plane's normal "
                  "and the range direction weaker");
  if (adv.empty()) adv.push_back("the pose set is well spread; for half the uncertainty use about 4x as many poses");
}

}  // namespace

Solution solve_registration(std::span<const Observation> obs, const SolveOptions& opt) {
  check_observations(obs, opt);
  Solution s;
  const RotationSpread rs = check_spread(obs, opt, s);
  Problem pb(obs, opt);
  double scale = 1;
  s.iterations = pb.solve_with_outliers(scale);
  final_pass(pb, scale, s);
  pose_advice(rs, s);
  return s;
}

}  // namespace sphered::registration
