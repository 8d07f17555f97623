// The registration: block: what sphered-register writes reads back, bad
// values name key, value and rule, and the propagation into the base frame.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include <yaml-cpp/yaml.h>

#include "registration/registration_config.hpp"
#include <Eigen/Dense>

#include "sim_robot.hpp"
#include "sphered/config_section.hpp"

using namespace sphered;
using namespace sphered::registration;

namespace {

RegistrationConfig parse(const std::string& yaml) {
  ConfigSection root(YAML::Load(yaml), "");
  ConfigSection s = root.section("registration");
  return parse_registration_config(s);
}

std::string error_of(const std::string& yaml) {
  try {
    parse(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<no error>";
}

}  // namespace

TEST(RegistrationConfig, AbsentMeansDisabled) { EXPECT_FALSE(parse("sphere: {radius_mm: 1}\n").enabled); }

TEST(RegistrationConfig, WrittenBlockReadsBack) {
  const auto cell = sim_robot::default_cell();
  std::mt19937 rng(5);
  const auto obs = sim_robot::observe(cell, 20, {}, {}, rng);
  SolveOptions opt;
  opt.robot = {0.02, 0.005};
  const Solution s = solve_registration(obs, opt);
  const std::string yaml = registration_yaml(s, "made by a test\nsecond line");
  const RegistrationConfig r = parse(yaml);
  ASSERT_TRUE(r.enabled);
  EXPECT_LT((r.R - s.R).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((r.t_mm - s.t_mm).norm(), 1e-8);
  EXPECT_LT((r.covariance - s.transform_covariance()).cwiseAbs().maxCoeff(), 1e-9 * s.covariance.cwiseAbs().maxCoeff());
  EXPECT_LT((r.flange_offset_mm - s.flange_offset_mm).norm(), 1e-8);
}

TEST(RegistrationConfig, SigmasAloneGiveADiagonalCovariance) {
  const RegistrationConfig r = parse(
      "registration:\n  rotation: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]\n  translation_mm: [100, 200, 300]\n"
      "  sigma_rotation_deg: [0.01, 0.02, 0.03]\n  sigma_translation_mm: [0.1, 0.2, 0.3]\n");
  EXPECT_NEAR(std::sqrt(r.covariance(2, 2)) * 180 / M_PI, 0.03, 1e-12);
  EXPECT_NEAR(std::sqrt(r.covariance(4, 4)), 0.2, 1e-12);
  EXPECT_EQ(r.covariance(0, 1), 0);
}

TEST(RegistrationConfig, BadValuesNameKeyValueAndRule) {
  const std::string ok_rest =
      "  translation_mm: [1, 2, 3]\n  sigma_rotation_deg: [0.01, 0.01, 0.01]\n  sigma_translation_mm: [0.1, 0.1, "
      "0.1]\n";
  EXPECT_NE(error_of("registration:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 2]]\n" + ok_rest)
                .find("key 'registration.rotation' = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]: must be a proper rotation"),
            std::string::npos);
  EXPECT_NE(
      error_of("registration:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n" + ok_rest).find("determinant +1"),
      std::string::npos);
  EXPECT_NE(error_of("registration:\n  rotation: [[1, 0], [0, 1]]\n" + ok_rest).find("must be a 3x3 rotation matrix"),
            std::string::npos);
  EXPECT_NE(error_of("registration:\n  translation_mm: [1, 2, 3]\n").find("key 'registration.rotation' = <missing>"),
            std::string::npos);
  EXPECT_NE(error_of("registration:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n  translation_mm: [1, 2, 3]\n")
                .find("key 'registration.covariance' = <missing>: required"),
            std::string::npos);
  EXPECT_NE(error_of("registration:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n  translation_mm: [1, 2, 3]\n"
                     "  sigma_rotation_deg: [0.01, -1, 0.01]\n  sigma_translation_mm: [0.1, 0.1, 0.1]\n")
                .find("key 'registration.sigma_rotation_deg'"),
            std::string::npos);
  EXPECT_NE(error_of("registration:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n" + ok_rest + "  colour: red\n")
                .find("registration.colour"),
            std::string::npos);
  // A covariance that is not positive semi-definite.
  std::string cov = "  covariance:\n";
  for (int r = 0; r < 6; ++r) {
    cov += "    - [";
    for (int c = 0; c < 6; ++c) cov += std::string(c ? ", " : "") + (r == c ? (r == 3 ? "-1" : "1") : "0");
    cov += "]\n";
  }
  EXPECT_NE(
      error_of("registration:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n  translation_mm: [1, 2, 3]\n" + cov)
          .find("must be a symmetric positive semi-definite 6x6 matrix"),
      std::string::npos);
}

// The base-frame covariance of a point: the camera's, rotated, plus the
// transform's, with its lever arm. Checked against a Monte Carlo of the model.
TEST(RegistrationConfig, ToBasePropagatesBothUncertainties) {
  RegistrationConfig reg;
  reg.enabled = true;
  reg.R = sim_robot::default_cell().R;
  reg.t_mm = Eigen::Vector3d(1000, 0, 500);
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Random();
  // Correlated, positive definite: rotation ~1e-4 rad, translation ~0.02 mm.
  const Eigen::Matrix<double, 6, 1> d(1e-4, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2);
  reg.covariance =
      d.asDiagonal() * (A * A.transpose() + 0.1 * Eigen::Matrix<double, 6, 6>::Identity()) * d.asDiagonal();
  const Eigen::Vector3d c(50, -30, 700);
  const Eigen::Matrix3d Sc = Eigen::Vector3d(1e-4, 1e-4, 9e-4).asDiagonal();
  Eigen::Vector3d x;
  Eigen::Matrix3d Sx;
  to_base(reg, c, Sc, x, Sx);
  EXPECT_LT((x - (reg.R * c + reg.t_mm)).norm(), 1e-12);
  std::mt19937 rng(9);
  std::normal_distribution<double> g;
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> L(reg.covariance);
  Eigen::Matrix3d mc = Eigen::Matrix3d::Zero();
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    Eigen::Matrix<double, 6, 1> z;
    for (int k = 0; k < 6; ++k) z(k) = g(rng);
    const Eigen::Matrix<double, 6, 1> dt = L.matrixL() * z;
    const Eigen::Vector3d dc(g(rng) * 0.01, g(rng) * 0.01, g(rng) * 0.03);
    const Eigen::Vector3d xi = exp_so3(dt.head<3>()) * reg.R * (c + dc) + reg.t_mm + dt.tail<3>();
    mc += (xi - x) * (xi - x).transpose();
  }
  mc /= n;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(std::sqrt(mc(k, k)) / std::sqrt(Sx(k, k)), 1.0, 0.03) << k;
}

namespace {

Eigen::Matrix3d rot(const Eigen::Vector3d& w) {
  const double a = w.norm();
  return a > 0 ? Eigen::AngleAxisd(a, w / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

Eigen::Vector3d log_rot(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

// A random positive definite 6x6 covariance with rotation sigmas ~ rot_rad
// and translation sigmas ~ t_mm, correlated between all six.
Eigen::Matrix<double, 6, 6> random_cov(std::mt19937& rng, double rot_rad, double t_mm) {
  std::uniform_real_distribution<double> u(-1, 1);
  Eigen::Matrix<double, 6, 6> A;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) A(r, c) = u(rng);
  const Eigen::Matrix<double, 6, 1> d =
      (Eigen::Matrix<double, 6, 1>() << rot_rad, rot_rad, rot_rad, t_mm, t_mm, t_mm).finished();
  return d.asDiagonal() * (A * A.transpose() / 6 + 0.2 * Eigen::Matrix<double, 6, 6>::Identity()) * d.asDiagonal();
}

}  // namespace

// base_T_target = base_T_camera * camera_T_target, and its 6x6 covariance
// (the target pose's plus the registration's) against a Monte Carlo that
// perturbs both transforms by their own covariances, composes them exactly
// and reads the error back with the matrix logarithm (Eigen's AngleAxis, not
// the code's own exp/skew). Fixed seed; 40000 draws give the sample
// covariance to ~1 % of its diagonal.
TEST(RegistrationConfig, TargetPoseToBaseComposesAndPropagatesBothCovariances) {
  std::mt19937 rng(20261215);
  RegistrationConfig reg;
  reg.enabled = true;
  reg.R = sim_robot::default_cell().R;
  reg.t_mm = Eigen::Vector3d(1100, -250, 900);
  // The registration: ~0.01 deg and ~0.05 mm; the target's pose: ~0.02 deg
  // and ~0.01 / 0.03 mm, so both terms and the lever arm (|R tt| ~ 500 mm,
  // 0.01 deg -> 0.09 mm) matter.
  reg.covariance = random_cov(rng, 1.7e-4, 0.05);
  TargetPose cam;
  const Eigen::Matrix3d Rt = rot(Eigen::Vector3d(0.3, -1.1, 2.4));
  const Eigen::Vector3d tt(-40, 25, 480);
  for (int r = 0; r < 3; ++r) {
    cam.translation_mm[r] = tt(r);
    for (int c = 0; c < 3; ++c) cam.rotation(r, c) = Rt(r, c);
  }
  Eigen::Matrix<double, 6, 6> Ct = random_cov(rng, 3.5e-4, 0.02);
  Ct.bottomRightCorner<3, 3>() += Eigen::Vector3d(0, 0, 0.03 * 0.03).asDiagonal().toDenseMatrix();
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) cam.covariance(r, c) = Ct(r, c);

  const TargetPose base = to_base(reg, cam);
  Eigen::Matrix3d Rb;
  Eigen::Vector3d tb;
  Eigen::Matrix<double, 6, 6> Cb;
  for (int r = 0; r < 3; ++r) {
    tb(r) = base.translation_mm[r];
    for (int c = 0; c < 3; ++c) Rb(r, c) = base.rotation(r, c);
  }
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) Cb(r, c) = base.covariance(r, c);
  // The composition: a point of the target lands where the two transforms,
  // applied one after the other, put it.
  for (const Eigen::Vector3d& x : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(70, 0, 0), Eigen::Vector3d(15, 48, -20)})
    EXPECT_LT((Rb * x + tb - (reg.R * (Rt * x + tt) + reg.t_mm)).norm(), 1e-9);
  EXPECT_LT((Rb.transpose() * Rb - Eigen::Matrix3d::Identity()).norm(), 1e-12);

  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> Lr(reg.covariance), Lt(Ct);
  std::normal_distribution<double> g;
  const auto draw = [&](const Eigen::LLT<Eigen::Matrix<double, 6, 6>>& L) {
    Eigen::Matrix<double, 6, 1> z;
    for (int k = 0; k < 6; ++k) z(k) = g(rng);
    return Eigen::Matrix<double, 6, 1>(L.matrixL() * z);
  };
  const int n = 40000;
  Eigen::Matrix<double, 6, 6> mc = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix<double, 6, 1> er = draw(Lr), et = draw(Lt);
    const Eigen::Matrix3d Rr = rot(er.head<3>()) * reg.R, Rti = rot(et.head<3>()) * Rt;
    const Eigen::Vector3d tr = reg.t_mm + er.tail<3>(), tti = tt + et.tail<3>();
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = log_rot(Rr * Rti * Rb.transpose());
    e.tail<3>() = Rr * tti + tr - tb;
    mc += e * e.transpose();
  }
  mc /= n;
  for (int r = 0; r < 6; ++r) {
    EXPECT_NEAR(std::sqrt(mc(r, r) / Cb(r, r)), 1.0, 0.025) << "sigma " << r;
    for (int c = 0; c < r; ++c)  // correlations to the sampling error of ~1/sqrt(n)
      EXPECT_NEAR(mc(r, c) / std::sqrt(mc(r, r) * mc(c, c)), Cb(r, c) / std::sqrt(Cb(r, r) * Cb(c, c)), 0.02)
          << r << "," << c;
  }
  // Neither term alone explains it: the registration's lever arm and the
  // pose's own uncertainty both count.
  RegistrationConfig exact = reg;
  exact.covariance.setZero();
  const TargetPose only_pose = to_base(exact, cam);
  EXPECT_LT(only_pose.covariance(3, 3), 0.8 * Cb(3, 3));
  TargetPose exact_pose = cam;
  exact_pose.covariance = cv::Matx<double, 6, 6>::zeros();
  const TargetPose only_reg = to_base(reg, exact_pose);
  EXPECT_LT(only_reg.covariance(0, 0), 0.8 * Cb(0, 0));
  // The sigmas the outputs publish are the roots of that diagonal, about the base axes.
  const cv::Vec3d sr = base.sigma_rotation_deg(), st = base.sigma_translation_mm();
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(st[k], std::sqrt(Cb(3 + k, 3 + k)), 1e-12);
    EXPECT_NEAR(sr[k], std::sqrt(Cb(k, k)) * 180 / std::numbers::pi, 1e-9);
  }
}

// to_base_frame fills the base-frame pose of every valid target, and of none
// without a registration or for a target without a valid pose.
TEST(RegistrationConfig, ToBaseFrameSetsTargetPosesOnlyWhenValidAndRegistered) {
  Measurement m;
  TargetResult seen, unseen;
  seen.name = "plate";
  seen.valid = true;
  seen.pose.translation_mm = {10, 20, 500};
  for (int k = 0; k < 6; ++k) seen.pose.covariance(k, k) = 1e-6;
  unseen.name = "other";
  m.targets = {seen, unseen};
  RegistrationConfig none;
  Measurement a = m;
  to_base_frame(none, a);
  EXPECT_FALSE(a.base_frame);
  EXPECT_FALSE(a.targets[0].base_valid);
  EXPECT_FALSE(a.targets[1].base_valid);
  RegistrationConfig reg;
  reg.enabled = true;
  reg.R = sim_robot::default_cell().R;
  reg.t_mm = Eigen::Vector3d(1000, 0, 500);
  for (int k = 0; k < 6; ++k) reg.covariance(k, k) = k < 3 ? 1e-8 : 1e-4;
  to_base_frame(reg, m);
  EXPECT_TRUE(m.base_frame);
  ASSERT_TRUE(m.targets[0].base_valid);
  EXPECT_FALSE(m.targets[1].base_valid);
  const TargetPose want = to_base(reg, seen.pose);
  EXPECT_LT(cv::norm(m.targets[0].pose_base.translation_mm - want.translation_mm), 1e-12);
  EXPECT_LT(cv::norm(m.targets[0].pose_base.covariance - want.covariance, cv::NORM_INF), 1e-18);
}
