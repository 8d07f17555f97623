#pragma once
// Camera-to-robot-base registration from one sphere on the robot flange
// (issue #12; the method and its figures: docs/registration.md).
//
// Model, for pose i: the robot reports its flange pose (R_i, t_i) in the base
// frame, the camera measures the sphere centre c_i in the camera frame, and
//     R * c_i + t = R_i * p + t_i
// with (R, t) the camera -> base transform (a camera-frame point x is at
// R x + t in the base frame) and p the sphere centre in flange coordinates.
// solve_registration() finds R, t and p jointly: a linear start (R relaxed to
// any 3x3 matrix, then projected onto SO(3), then t and p again given R),
// then Gauss-Newton on the weighted residuals with a Huber loss per pose,
// outlier poses flagged and left out, and the covariance of the solution.
//
// Pure computation, no I/O; any thread. Bad data (too few poses, degenerate
// poses) throws InputError naming the problem: this is a tool's start-up path.
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "registration/robot_pose.hpp"

namespace sphered::registration {

struct Observation {
  std::string label;               // frame name or row, for messages
  FlangePose flange;               // the robot's flange pose (base frame), as reported
  Eigen::Vector3d sphere_cam_mm;   // the measured sphere centre, camera frame
  Eigen::Matrix3d sphere_cov_mm2;  // its covariance (camera frame), mm^2
};

// The robot's own pose error, 1 sigma per axis: translation of the flange (mm)
// and rotation of the flange about its own axes (deg). They enter each pose's
// residual covariance; state the robot's accuracy over the poses used, not its
// (much smaller) repeatability, unless every pose is measured the same way.
struct RobotNoise {
  double translation_mm = 0.05;
  double rotation_deg = 0.01;
};

struct SolveOptions {
  RobotNoise robot;
  int min_poses = 6;           // fewer usable poses: refused
  double huber_k = 2.8;        // Huber threshold on the pose's normalised residual (sqrt chi2(3) 95 %)
  double outlier_sigma = 4.0;  // a pose whose normalised residual exceeds this is an outlier (chi2(3) 99.9 %: 4.03)
  double min_rotation_spread_deg = 5;  // RMS flange tilt about the weakest axis below this: degenerate
  double min_position_spread_mm = 10;  // RMS spread of the sphere positions along their 2nd axis below this: degenerate
  int max_iterations = 50;
};

struct PoseResidual {
  std::string label;
  Eigen::Vector3d residual_mm = Eigen::Vector3d::Zero();  // R c_i + t - (R_i p + t_i), base frame
  double norm_mm = 0;
  double normalised = 0;  // sqrt(r' S^-1 r), S the pose's residual covariance
  bool outlier = false;
};

// How well the pose set determines the solution, and what to change.
struct SpreadReport {
  Eigen::Vector3d position_sd_mm;  // sd of the sphere positions along their principal axes (largest first)
  Eigen::Vector3d
      rotation_rms_deg;  // RMS flange rotation from the mean orientation about its principal axes (largest first)
  Eigen::Vector3d weakest_rotation_axis_base;  // base-frame axis the flange was rotated about least
  std::vector<std::string> advice;             // human-readable recommendations
};

struct Solution {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();             // camera -> base rotation
  Eigen::Vector3d t_mm = Eigen::Vector3d::Zero();              // camera -> base translation (camera origin in base)
  Eigen::Vector3d flange_offset_mm = Eigen::Vector3d::Zero();  // sphere centre, flange frame
  // Covariance of (w, t, p): w the rotation error as a small rotation applied
  // on the left (R_true = exp([w]x) R), radians, base frame; t and p in mm.
  Eigen::Matrix<double, 9, 9> covariance = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Vector3d sigma_rotation_deg = Eigen::Vector3d::Zero();    // sqrt(diag) of the w block, degrees
  Eigen::Vector3d sigma_translation_mm = Eigen::Vector3d::Zero();  // of t
  Eigen::Vector3d sigma_offset_mm = Eigen::Vector3d::Zero();       // of p
  std::vector<PoseResidual> residuals;                             // one per observation, in input order
  int poses_used = 0;                                              // inliers
  double rms_mm = 0;                                               // RMS residual norm over the inliers
  double chi2 = 0;                 // sum of squared normalised residuals over the inliers
  int dof = 0;                     // 3 * inliers - 9
  double variance_factor = 1;      // chi2 / dof
  bool covariance_scaled = false;  // residuals larger than the stated noise: covariance multiplied by variance_factor
  double robust_scale =
      1;  // median-based residual scale in units of the stated noise (>= 1); outliers are above outlier_sigma x this
  int iterations = 0;
  SpreadReport spread;
  std::vector<std::string> warnings;

  // The 6x6 (w, t) block: what the daemon needs to propagate into base-frame positions.
  Eigen::Matrix<double, 6, 6> transform_covariance() const { return covariance.topLeftCorner<6, 6>(); }
};

Solution solve_registration(std::span<const Observation> obs, const SolveOptions& opt = {});

// The covariance of the residual of one pose at the solution (camera noise
// rotated into the base frame plus the robot's noise); exposed for the tests.
Eigen::Matrix3d residual_covariance(const Observation& o, const Eigen::Matrix3d& R,
                                    const Eigen::Vector3d& flange_offset_mm, const RobotNoise& robot);

Eigen::Matrix3d skew(const Eigen::Vector3d& v);
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w);

}  // namespace sphered::registration
