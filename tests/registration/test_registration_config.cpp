// The registration: block: what sphered-register writes reads back, bad
// values name key, value and rule, and the propagation into the base frame.
#include <gtest/gtest.h>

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
