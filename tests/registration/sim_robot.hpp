#pragma once
// A simulated robot cell for the registration tests: a known camera -> base
// transform and sphere offset on the flange, poses spread over a volume in
// front of the camera, Gaussian noise on the measured sphere centres and on
// the robot's reported poses. The truth is returned for checking only.
#include <random>
#include <vector>

#include "registration/solver.hpp"

namespace sim_robot {

struct Cell {
  Eigen::Matrix3d R;  // camera -> base
  Eigen::Vector3d t_mm;
  Eigen::Vector3d offset_mm;  // sphere centre, flange frame
};

struct Noise {
  double cam_xy_mm = 0.005;  // per-axis 1 sigma of the measured centre (camera frame)
  double cam_z_mm = 0.03;    // range: the weakest axis
  double robot_mm = 0.02;    // flange translation, per axis
  double robot_deg = 0.005;  // flange rotation, per axis
};

struct PoseSpread {
  double tilt_deg = 30;  // flange rotation from the nominal orientation, uniform in a ball
  double x_mm = 150, y_mm = 100, zmin_mm = 500, zmax_mm = 800;  // sphere positions, camera frame
  bool single_axis = false;                                     // all tilts about one flange axis (degenerate)
};

Cell default_cell();

// n observations; the reported covariance is the true one of the camera noise.
// true_cam (optional): the noise-free sphere centres, camera frame (to render them).
std::vector<sphered::registration::Observation> observe(const Cell& cell, int n, const Noise& noise,
                                                        const PoseSpread& spread, std::mt19937& rng,
                                                        std::vector<Eigen::Vector3d>* true_cam = nullptr);

// The rotation error w with R_true = exp([w]x) R_est, radians.
Eigen::Vector3d rotation_error(const Eigen::Matrix3d& R_true, const Eigen::Matrix3d& R_est);

}  // namespace sim_robot
