#pragma once
// The daemon's `registration:` block (camera -> robot base transform and its
// uncertainty, written by sphered-register) and the propagation of a sphere's
// camera-frame position and covariance into the base frame.
//
// Parsed once at start-up (throws ConfigError naming key, value and rule);
// to_base() is a pure function the measurement thread calls per sphere.
#include <string>

#include <Eigen/Core>

#include "sphered/measurement.hpp"

namespace sphered {
class ConfigSection;
}

namespace sphered::registration {

struct Solution;

struct RegistrationConfig {
  bool enabled = false;                             // a registration: block is present
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // registration.rotation: camera -> base, 3x3
  Eigen::Vector3d t_mm = Eigen::Vector3d::Zero();   // registration.translation_mm
  // registration.covariance (6x6, rx ry rz in rad as a small rotation applied
  // on the left in the base frame, then tx ty tz in mm), or the diagonal one
  // from registration.sigma_rotation_deg and registration.sigma_translation_mm.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Vector3d flange_offset_mm = Eigen::Vector3d::Zero();  // registration.flange_offset_mm (informative)
};

// `s` is the registration section; an empty one means "not configured".
RegistrationConfig parse_registration_config(ConfigSection& s);

// A camera-frame point and its covariance in the base frame: x = R c + t,
// S = R Sc R' + J C J' with J = [-[R c]x, I] (the transform's own uncertainty).
void to_base(const RegistrationConfig& reg, const Eigen::Vector3d& c_mm, const Eigen::Matrix3d& cov_c_mm2,
             Eigen::Vector3d& x_mm, Eigen::Matrix3d& cov_x_mm2);

// A target pose (target -> camera, covariance in the camera frame, see
// TargetPose) as target -> robot base: rotation R Rt, translation R tt + t,
// and the covariance of (w about the base axes, dt in base mm)
//   A Ct A' + B C B',  A = diag(R, R),  B = [[I, 0], [-[R tt]x, I]],
// the pose's own and the transform's (C = reg.covariance, which is the same
// in every frame: it does not average out). Pure; any thread.
TargetPose to_base(const RegistrationConfig& reg, const TargetPose& camera_pose);

// Fills position_base_mm, sigma_base_mm and sigma_base_3d_mm of every valid
// sphere of `m` and pose_base / base_valid of every valid target (measurement
// thread, after the pipeline). The camera-frame covariance of a sphere is its
// per-axis sigma_mm (diagonal); a sphere without a finite sigma gets its base
// position and NaN sigmas. A target's is its full 6x6 pose covariance.
void to_base_frame(const RegistrationConfig& reg, Measurement& m);

// The `registration:` YAML block for a solution (what sphered-register
// writes; parse_registration_config() reads it back). `comment` lines are
// written as YAML comments above the block.
std::string registration_yaml(const Solution& s, const std::string& comment);

}  // namespace sphered::registration
