#include "registration/registration_config.hpp"

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <sstream>

#include <Eigen/Dense>

#include "registration/solver.hpp"
#include "sphered/config_section.hpp"

namespace sphered::registration {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// A rows x cols matrix of finite numbers (a list of rows).
Eigen::MatrixXd matrix(ConfigSection& s, const std::string& key, int rows, int cols, const std::string& rule) {
  const YAML::Node n = s.raw(key);
  const std::string kp = s.key_path(key);
  if (!n) throw ConfigError(kp, "<missing>", rule + " (required)");
  if (!n.IsSequence() || static_cast<int>(n.size()) != rows) throw ConfigError(kp, ConfigSection::render(n), rule);
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    const YAML::Node row = n[static_cast<std::size_t>(r)];
    if (!row.IsSequence() || static_cast<int>(row.size()) != cols)
      throw ConfigError(kp, ConfigSection::render(n), rule);
    for (int c = 0; c < cols; ++c) {
      double v = 0;
      const YAML::Node e = row[static_cast<std::size_t>(c)];
      if (!e.IsScalar() || !YAML::convert<double>::decode(e, v) || !std::isfinite(v))
        throw ConfigError(kp, ConfigSection::render(n), rule);
      m(r, c) = v;
    }
  }
  return m;
}

Eigen::Vector3d vec3(ConfigSection& s, const std::string& key, double min, double max, const std::string& what) {
  const auto v = s.numbers(key, 3, 3);
  for (double x : v)
    if (!std::isfinite(x) || x < min || x > max) s.fail(key, ConfigSection::render(s.raw(key)), "must be " + what);
  return {v[0], v[1], v[2]};
}

void put_num(std::ostringstream& o, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.12g", v);
  o << buf;
}

void put_vec(std::ostringstream& o, const Eigen::VectorXd& v) {
  o << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) o << ", ";
    put_num(o, v(i));
  }
  o << "]";
}

}  // namespace

RegistrationConfig parse_registration_config(ConfigSection& s) {
  RegistrationConfig reg;
  if (s.empty()) return reg;
  reg.enabled = true;
  const Eigen::Matrix3d R =
      matrix(s, "rotation", 3, 3, "must be a 3x3 rotation matrix [[r00, r01, r02], [...], [...]] (camera -> base)");
  if (!((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6) || !(R.determinant() > 0))
    s.fail("rotation", ConfigSection::render(s.raw("rotation")),
           "must be a proper rotation: orthonormal to 1e-6 and determinant +1");
  // Re-orthonormalised: the file has 12 significant digits.
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  reg.R = svd.matrixU() * svd.matrixV().transpose();
  reg.t_mm = vec3(s, "translation_mm", -1e6, 1e6, "[x, y, z] in mm, each within +-1e6");
  const bool has_cov = s.has("covariance");
  const bool has_sig = s.has("sigma_rotation_deg") || s.has("sigma_translation_mm");
  if (!has_cov && !has_sig)
    s.fail("covariance", "<missing>",
           "required: the transform's uncertainty, either covariance (6x6) or sigma_rotation_deg and "
           "sigma_translation_mm (sphered-register writes both)");
  Eigen::Vector3d sr = Eigen::Vector3d::Zero(), st = Eigen::Vector3d::Zero();
  if (has_sig) {
    sr = vec3(s, "sigma_rotation_deg", 0, 180, "[sx, sy, sz], 1 sigma in degrees, each in [0, 180]");
    st = vec3(s, "sigma_translation_mm", 0, 1e6, "[sx, sy, sz], 1 sigma in mm, each in [0, 1e6]");
  }
  if (has_cov) {
    const char* rule = "must be a symmetric positive semi-definite 6x6 matrix (rx, ry, rz rad; tx, ty, tz mm)";
    const Eigen::MatrixXd C = matrix(s, "covariance", 6, 6, rule);
    const double scale = C.cwiseAbs().maxCoeff();
    if (!((C - C.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * scale))
      s.fail("covariance", ConfigSection::render(s.raw("covariance")), rule);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (C + C.transpose()));
    if (es.eigenvalues().minCoeff() < -1e-9 * scale)
      s.fail("covariance", ConfigSection::render(s.raw("covariance")), rule);
    reg.covariance = 0.5 * (C + C.transpose());
    if (has_sig) {
      const char* agree = "must agree with the square roots of registration.covariance's diagonal (within 1 %)";
      for (int k = 0; k < 3; ++k) {
        const double a = std::sqrt(std::max(0.0, reg.covariance(k, k))) / kDeg;
        const double b = std::sqrt(std::max(0.0, reg.covariance(3 + k, 3 + k)));
        if (std::abs(a - sr(k)) > 0.01 * a + 1e-9)
          s.fail("sigma_rotation_deg", ConfigSection::render(s.raw("sigma_rotation_deg")), agree);
        if (std::abs(b - st(k)) > 0.01 * b + 1e-9)
          s.fail("sigma_translation_mm", ConfigSection::render(s.raw("sigma_translation_mm")), agree);
      }
    }
  } else {
    for (int k = 0; k < 3; ++k) {
      reg.covariance(k, k) = std::pow(sr(k) * kDeg, 2);
      reg.covariance(3 + k, 3 + k) = st(k) * st(k);
    }
  }
  // Informative keys sphered-register writes; read so the strict parser accepts them.
  if (s.has("flange_offset_mm")) reg.flange_offset_mm = vec3(s, "flange_offset_mm", -1e6, 1e6, "[x, y, z] in mm");
  if (s.has("sigma_flange_offset_mm")) vec3(s, "sigma_flange_offset_mm", 0, 1e6, "[sx, sy, sz] in mm, >= 0");
  s.number("rms_mm", 0, 0, 1e6);
  s.integer("poses_used", 0, 0, 1000000);
  s.string("convention", "");
  s.string("created", "");
  s.finish();
  return reg;
}

void to_base(const RegistrationConfig& reg, const Eigen::Vector3d& c, const Eigen::Matrix3d& cov_c, Eigen::Vector3d& x,
             Eigen::Matrix3d& cov_x) {
  const Eigen::Vector3d rc = reg.R * c;
  x = rc + reg.t_mm;
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = -skew(rc);
  J.rightCols<3>().setIdentity();
  cov_x = reg.R * cov_c * reg.R.transpose() + J * reg.covariance * J.transpose();
}

TargetPose to_base(const RegistrationConfig& reg, const TargetPose& p) {
  Eigen::Matrix3d Rt;
  Eigen::Vector3d tt;
  Eigen::Matrix<double, 6, 6> Ct;
  for (int r = 0; r < 3; ++r) {
    tt(r) = p.translation_mm[r];
    for (int c = 0; c < 3; ++c) Rt(r, c) = p.rotation(r, c);
  }
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) Ct(r, c) = p.covariance(r, c);
  const Eigen::Matrix3d Rb = reg.R * Rt;
  const Eigen::Vector3d rt = reg.R * tt;
  const Eigen::Vector3d tb = rt + reg.t_mm;
  // exp([w]) R exp([wt]) Rt = exp([w + R wt]) R Rt, and the translation moves
  // by R dt + dt_reg - [R tt]x w (the lever arm of the transform's rotation).
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero(), B = Eigen::Matrix<double, 6, 6>::Identity();
  A.topLeftCorner<3, 3>() = reg.R;
  A.bottomRightCorner<3, 3>() = reg.R;
  B.bottomLeftCorner<3, 3>() = -skew(rt);
  Eigen::Matrix<double, 6, 6> Cb = A * Ct * A.transpose() + B * reg.covariance * B.transpose();
  Cb = 0.5 * (Cb + Cb.transpose());
  TargetPose out;
  for (int r = 0; r < 3; ++r) {
    out.translation_mm[r] = tb(r);
    for (int c = 0; c < 3; ++c) out.rotation(r, c) = Rb(r, c);
  }
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) out.covariance(r, c) = Cb(r, c);
  return out;
}

void to_base_frame(const RegistrationConfig& reg, Measurement& m) {
  if (!reg.enabled) return;
  m.base_frame = true;
  for (TargetResult& t : m.targets) {
    t.base_valid = t.valid;
    if (t.valid) t.pose_base = to_base(reg, t.pose);
  }
  for (SphereResult& s : m.spheres) {
    if (!s.valid) continue;
    const Eigen::Vector3d c(s.position_mm[0], s.position_mm[1], s.position_mm[2]);
    const Eigen::Vector3d sc(s.sigma_mm[0], s.sigma_mm[1], s.sigma_mm[2]);
    Eigen::Vector3d x;
    Eigen::Matrix3d S;
    to_base(reg, c, sc.allFinite() ? Eigen::Matrix3d(sc.cwiseAbs2().asDiagonal()) : Eigen::Matrix3d::Zero(), x, S);
    s.position_base_mm = cv::Vec3d(x.x(), x.y(), x.z());
    if (sc.allFinite()) {
      s.sigma_base_mm = cv::Vec3d(std::sqrt(S(0, 0)), std::sqrt(S(1, 1)), std::sqrt(S(2, 2)));
      s.sigma_base_3d_mm = std::sqrt(S.trace());
    }
  }
}

std::string registration_yaml(const Solution& s, const std::string& comment) {
  std::ostringstream o;
  std::istringstream cin(comment);
  std::string line;
  while (std::getline(cin, line)) o << "# " << line << "\n";
  o << "registration:\n";
  o << "  # camera -> robot base: a camera-frame point x is at rotation * x + translation_mm\n";
  o << "  rotation:\n";
  for (int r = 0; r < 3; ++r) {
    o << "    - ";
    put_vec(o, s.R.row(r).transpose());
    o << "\n";
  }
  o << "  translation_mm: ";
  put_vec(o, s.t_mm);
  o << "\n  # 1 sigma about / along the base axes\n  sigma_rotation_deg: ";
  put_vec(o, s.sigma_rotation_deg);
  o << "\n  sigma_translation_mm: ";
  put_vec(o, s.sigma_translation_mm);
  o << "\n  # (rx, ry, rz rad: a small rotation applied on the left, base frame; tx, ty, tz mm)\n  covariance:\n";
  const auto C = s.transform_covariance();
  for (int r = 0; r < 6; ++r) {
    o << "    - ";
    put_vec(o, C.row(r).transpose());
    o << "\n";
  }
  o << "  # the sphere centre in flange coordinates, and the fit\n  flange_offset_mm: ";
  put_vec(o, s.flange_offset_mm);
  o << "\n  sigma_flange_offset_mm: ";
  put_vec(o, s.sigma_offset_mm);
  o << "\n  rms_mm: ";
  put_num(o, s.rms_mm);
  o << "\n  poses_used: " << s.poses_used << "\n";
  return o.str();
}

}  // namespace sphered::registration
