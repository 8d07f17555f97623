// The registration solver on a simulated robot cell (sim_robot.hpp) with
// fixed seeds: recovery within the reported uncertainty, honesty of that
// uncertainty over many seeds, outlier poses, degenerate pose sets.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include <Eigen/Dense>

#include "sim_robot.hpp"

using namespace sphered::registration;

namespace {

SolveOptions options_for(const sim_robot::Noise& n) {
  SolveOptions o;
  o.robot.translation_mm = n.robot_mm;
  o.robot.rotation_deg = n.robot_deg;
  return o;
}

// Errors of (w, t, p) against the truth, and the same divided by the reported sigma.
struct Errors {
  Eigen::Matrix<double, 9, 1> e;
  Eigen::Matrix<double, 9, 1> z;
  double mahalanobis6 = 0;  // e' C^-1 e over the transform's 6 parameters
};

Errors errors(const sim_robot::Cell& cell, const Solution& s) {
  Errors r;
  r.e.head<3>() = sim_robot::rotation_error(cell.R, s.R);
  r.e.segment<3>(3) = cell.t_mm - s.t_mm;
  r.e.tail<3>() = cell.offset_mm - s.flange_offset_mm;
  for (int k = 0; k < 9; ++k) r.z(k) = r.e(k) / std::sqrt(s.covariance(k, k));
  const Eigen::Matrix<double, 6, 1> e6 = r.e.head<6>();
  r.mahalanobis6 = e6.dot(s.transform_covariance().ldlt().solve(e6));
  return r;
}

std::string message_of(const std::vector<Observation>& obs, const SolveOptions& opt = {}) {
  try {
    solve_registration(obs, opt);
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no error>";
}

}  // namespace

TEST(RegistrationSolver, RecoversTransformWithinThreeSigma) {
  const auto cell = sim_robot::default_cell();
  const sim_robot::Noise noise;
  for (int n : {15, 20, 30}) {
    std::mt19937 rng(1000 + n);
    const auto obs = sim_robot::observe(cell, n, noise, {}, rng);
    const Solution s = solve_registration(obs, options_for(noise));
    const Errors e = errors(cell, s);
    for (int k = 0; k < 9; ++k)
      EXPECT_LT(std::abs(e.z(k)), 3.0) << "n " << n << " parameter " << k << " error " << e.e(k);
    EXPECT_EQ(s.poses_used, n);
    EXPECT_FALSE(s.covariance_scaled);
    // The figures are of the expected size: noise ~0.03 mm per pose, 15-30 poses.
    EXPECT_LT(s.sigma_translation_mm.maxCoeff(), 0.1);
    EXPECT_LT(s.sigma_rotation_deg.maxCoeff(), 0.01);
    EXPECT_LT(s.rms_mm, 0.1);
    for (const auto& r : s.residuals) EXPECT_FALSE(r.outlier) << r.label << " " << r.normalised;
  }
}

// Over many seeds the normalised errors have unit RMS (the reported
// covariance is neither too small nor too large), for the transform's six
// parameters and for the flange offset.
TEST(RegistrationSolver, UncertaintyIsHonestOverManySeeds) {
  const auto cell = sim_robot::default_cell();
  const sim_robot::Noise noise;
  double sum_z2 = 0, sum_p2 = 0, sum_m = 0;
  int count = 0, within3 = 0, seeds = 200;
  for (int seed = 0; seed < seeds; ++seed) {
    std::mt19937 rng(seed);
    const auto obs = sim_robot::observe(cell, 20, noise, {}, rng);
    const Solution s = solve_registration(obs, options_for(noise));
    const Errors e = errors(cell, s);
    for (int k = 0; k < 6; ++k) {
      sum_z2 += e.z(k) * e.z(k);
      within3 += std::abs(e.z(k)) < 3;
      ++count;
    }
    for (int k = 6; k < 9; ++k) sum_p2 += e.z(k) * e.z(k);
    sum_m += e.mahalanobis6;
  }
  const double rms = std::sqrt(sum_z2 / count), rms_p = std::sqrt(sum_p2 / (3.0 * seeds));
  const double mean_m = sum_m / seeds / 6;
  std::printf("transform |error|/sigma RMS %.3f, within 3 sigma %.1f %%, offset RMS %.3f, Mahalanobis / 6 %.3f\n", rms,
              100.0 * within3 / count, rms_p, mean_m);
  EXPECT_GT(rms, 0.7);
  EXPECT_LT(rms, 1.5);
  EXPECT_GT(rms_p, 0.7);
  EXPECT_LT(rms_p, 1.5);
  EXPECT_GT(mean_m, 0.7);
  EXPECT_LT(mean_m, 1.5);
  EXPECT_GE(100.0 * within3 / count, 98.0);
}

// The robot is noisier than stated: the residuals say so, the covariance is
// scaled up and stays honest instead of claiming a precision nobody has.
TEST(RegistrationSolver, UnderstatedRobotNoiseScalesTheCovarianceUp) {
  const auto cell = sim_robot::default_cell();
  sim_robot::Noise actual;
  actual.robot_mm = 0.15;
  actual.robot_deg = 0.02;
  sim_robot::Noise stated;  // 0.02 mm, 0.005 deg
  double sum_z2 = 0;
  int count = 0, scaled = 0;
  for (int seed = 0; seed < 100; ++seed) {
    std::mt19937 rng(5000 + seed);
    const auto obs = sim_robot::observe(cell, 20, actual, {}, rng);
    const Solution s = solve_registration(obs, options_for(stated));
    scaled += s.covariance_scaled;
    const Errors e = errors(cell, s);
    for (int k = 0; k < 6; ++k) sum_z2 += e.z(k) * e.z(k), ++count;
  }
  const double rms = std::sqrt(sum_z2 / count);
  std::printf("understated noise: scaled in %d of 100, |error|/sigma RMS %.3f\n", scaled, rms);
  EXPECT_GE(scaled, 95);
  EXPECT_LT(rms, 1.5);
  EXPECT_GT(rms, 0.7);
}

TEST(RegistrationSolver, OutlierPoseIsFlaggedAndLeftOut) {
  const auto cell = sim_robot::default_cell();
  const sim_robot::Noise noise;
  std::mt19937 rng(77);
  auto obs = sim_robot::observe(cell, 20, noise, {}, rng);
  // Pose 7: the robot reported the wrong pose (a 2 mm slip); pose 13: the sphere was measured 1.5 mm off.
  obs[7].flange.t_mm += Eigen::Vector3d(2.0, 0, 0);
  obs[13].sphere_cam_mm += Eigen::Vector3d(0, 1.0, 1.0);
  const Solution s = solve_registration(obs, options_for(noise));
  for (std::size_t i = 0; i < obs.size(); ++i)
    EXPECT_EQ(s.residuals[i].outlier, i == 7 || i == 13) << i << " normalised " << s.residuals[i].normalised;
  EXPECT_EQ(s.poses_used, 18);
  EXPECT_GT(s.residuals[7].norm_mm, 1.5);
  const Errors e = errors(cell, s);
  for (int k = 0; k < 9; ++k) EXPECT_LT(std::abs(e.z(k)), 3.0) << k;
  ASSERT_FALSE(s.warnings.empty());
  EXPECT_NE(s.warnings.back().find("2 outlier pose(s) left out"), std::string::npos);
}

TEST(RegistrationSolver, DegeneratePoseSetsAreRefusedWithTheReason) {
  const auto cell = sim_robot::default_cell();
  const sim_robot::Noise noise;
  std::mt19937 rng(3);
  // Too few.
  EXPECT_NE(message_of(sim_robot::observe(cell, 5, noise, {}, rng)).find("too few poses: 5 usable, at least 6 needed"),
            std::string::npos);
  // Every rotation about the flange's z axis.
  sim_robot::PoseSpread one_axis;
  one_axis.single_axis = true;
  const std::string m1 = message_of(sim_robot::observe(cell, 20, noise, one_axis, rng));
  EXPECT_NE(m1.find("degenerate poses: all flange rotations are about one axis"), std::string::npos) << m1;
  // No rotation at all.
  sim_robot::PoseSpread fixed;
  fixed.tilt_deg = 0.5;
  const std::string m2 = message_of(sim_robot::observe(cell, 20, noise, fixed, rng));
  EXPECT_NE(m2.find("degenerate poses: the flange orientation hardly changes"), std::string::npos) << m2;
  // Sphere positions on one line (x only).
  sim_robot::PoseSpread line;
  line.y_mm = 0.5;
  line.zmin_mm = 600;
  line.zmax_mm = 600.5;
  const std::string m3 = message_of(sim_robot::observe(cell, 20, noise, line, rng));
  EXPECT_NE(m3.find("degenerate poses: the sphere positions lie (nearly) on one line"), std::string::npos) << m3;
}

TEST(RegistrationSolver, AdviceNamesTheWeakDirection) {
  const auto cell = sim_robot::default_cell();
  const sim_robot::Noise noise;
  std::mt19937 rng(11);
  sim_robot::PoseSpread small;
  small.tilt_deg = 12;  // enough to solve, little to solve it well
  const auto obs = sim_robot::observe(cell, 10, noise, small, rng);
  const Solution s = solve_registration(obs, options_for(noise));
  bool more_poses = false, more_tilt = false;
  for (const auto& a : s.spread.advice) {
    more_poses |= a.find("use 15-30 poses (now 10)") != std::string::npos;
    more_tilt |= a.find("tilt the flange more") != std::string::npos;
  }
  EXPECT_TRUE(more_poses);
  EXPECT_TRUE(more_tilt);
  // A good set gets no complaints.
  std::mt19937 rng2(12);
  const Solution g = solve_registration(sim_robot::observe(cell, 25, noise, {}, rng2), options_for(noise));
  ASSERT_EQ(g.spread.advice.size(), 1u) << g.spread.advice[0];
  EXPECT_NE(g.spread.advice[0].find("well spread"), std::string::npos);
}
