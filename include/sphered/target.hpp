#pragma once
// Rigid targets in a measured frame (issue #12): the pose of each configured
// target and how its spheres were matched. Value types, produced by the
// measurement thread (src/targets/, called at the end of Pipeline::measure)
// and read by JSON Lines, Modbus and the registration. docs/targets.md
// describes the method and the conventions.
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace sphered {

// A rigid transform target -> camera with its uncertainty:
//   x_camera = rotation * x_target + translation_mm.
// covariance: 6x6 of the perturbation (w, dt): w the rotation vector (rad) of
// a small rotation applied on the left in the camera frame,
// rotation_true = exp([w]x) * rotation, and dt (mm) of translation_mm. So the
// first three rows are the rotation's uncertainty about the camera's x, y, z
// axes, the last three the translation's, both in the camera frame.
// TargetResult::pose_base is the same type in the robot base frame: there
// "camera" reads "robot base" throughout (axes, sigmas, Euler angles).
struct TargetPose {
  cv::Matx33d rotation = cv::Matx33d::eye();
  cv::Vec3d translation_mm{0, 0, 0};
  cv::Matx<double, 6, 6> covariance = cv::Matx<double, 6, 6>::zeros();

  // Unit quaternion (w, x, y, z) of `rotation`, w >= 0.
  std::array<double, 4> quaternion() const;
  // Z-Y-X Euler angles in degrees: rotation = Rz(rz) * Ry(ry) * Rx(rx) (yaw about
  // the camera's z, then pitch about the new y, then roll about the newest x;
  // the convention KUKA's A, B, C use). {rz, ry, rx}.
  std::array<double, 3> euler_zyx_deg() const;
  cv::Vec3d sigma_translation_mm() const;  // 1 sigma per camera axis
  cv::Vec3d sigma_rotation_deg() const;    // 1 sigma about each camera axis
};

// One configured sphere of a target in one frame.
struct TargetSphereMatch {
  int id = -1;           // the frame's sphere id it was matched to; -1 = not seen
  bool used = false;     // took part in the pose
  bool outlier = false;  // matched, but its residual exceeded outlier_sigma: "moved or damaged"
  cv::Vec3d residual_mm{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::quiet_NaN()};   // measured - posed nominal, camera frame
  double residual_sigma = std::numeric_limits<double>::quiet_NaN();  // Mahalanobis norm of the residual
                                                                     // (leave-one-out when >= 4 spheres)
};

struct TargetResult {
  std::string name;
  bool valid = false;                                        // a pose from >= 3 spheres with honest uncertainty
  std::string reason;                                        // why !valid, or a note (outliers left out)
  int spheres_matched = 0;                                   // matched by distance (including outliers)
  int spheres_used = 0;                                      // in the pose
  TargetPose pose;                                           // valid only
  double rms_mm = std::numeric_limits<double>::quiet_NaN();  // RMS of |residual| over the used spheres
  double chi2 = std::numeric_limits<double>::quiet_NaN();    // sum of squared normalised residuals (3n - 6 dof)
  std::vector<TargetSphereMatch> spheres;                    // one per configured sphere, in config order
  // Calibration self-check: measured against nominal inter-sphere distances.
  double scale_error_ppm = std::numeric_limits<double>::quiet_NaN();          // this frame
  double scale_sigma_ppm = std::numeric_limits<double>::quiet_NaN();          // its 1 sigma
  double running_scale_error_ppm = std::numeric_limits<double>::quiet_NaN();  // over the last scale_window frames
  double running_scale_sigma_ppm = std::numeric_limits<double>::quiet_NaN();  // its 1 sigma
  bool scale_alarm = false;                                                   // |running| > max_scale_error_ppm
  // Robot base frame (issue #12, docs/registration.md): base_T_target =
  // base_T_camera * pose, its covariance the pose's and the registration's
  // together. Set (base_valid) only for a valid pose with `registration:`
  // configured; otherwise base_valid is false and pose_base is not meaningful.
  bool base_valid = false;
  TargetPose pose_base;
};

}  // namespace sphered
