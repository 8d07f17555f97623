#pragma once
// Robot flange poses in the robots' own conventions, and the pose file that
// sphered-register reads (docs/registration.md, "The pose file").
//
// A flange pose is the flange frame expressed in the robot base frame:
// a point p given in flange coordinates is at R * p + t in base coordinates.
// Every conversion below returns that (R, t), t in millimetres.
//
// Pure functions and value types; any thread.
#include <array>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sphered/enum_names.hpp"

namespace sphered::registration {

enum class PoseConvention {
  kuka,   // X Y Z mm, A B C deg: R = Rz(A) * Ry(B) * Rx(C) (intrinsic Z-Y'-X'')
  abb,    // x y z mm, q1 q2 q3 q4 = w x y z (unit quaternion, RAPID pose/robtarget)
  fanuc,  // X Y Z mm, W P R deg: fixed axes X then Y then Z, R = Rz(R) * Ry(P) * Rx(W)
  ur,     // x y z m, rx ry rz rad: rotation vector (axis * angle), as get_actual_tcp_pose()
};
inline constexpr EnumTable<PoseConvention, 4> kPoseConventionNames{{{PoseConvention::kuka, "kuka"},
                                                                    {PoseConvention::abb, "abb"},
                                                                    {PoseConvention::fanuc, "fanuc"},
                                                                    {PoseConvention::ur, "ur"}}};

// The value columns of a convention, in file order (6 or 7 names).
std::span<const char* const> pose_columns(PoseConvention c);

struct FlangePose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_mm = Eigen::Vector3d::Zero();
};

// Bad input to the registration (pose file, measurements, degenerate data).
// what() names the problem; the tool prints it and exits 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// values: the convention's columns in pose_columns() order, in its units.
// Throws InputError for non-finite values or a quaternion that is not unit
// length (|q| off by more than 1e-3: a typo, not rounding).
FlangePose to_flange_pose(PoseConvention c, std::span<const double> values);

// The inverse: a pose as the convention's values (the same columns and
// units), e.g. to enter the camera frame into the robot as a base / user frame.
// KUKA / Fanuc angles come back with B (P) in [-90, 90] deg.
std::vector<double> from_flange_pose(PoseConvention c, const FlangePose& p);

// Elementary rotations (radians), right-handed, active.
Eigen::Matrix3d rot_x(double a);
Eigen::Matrix3d rot_y(double a);
Eigen::Matrix3d rot_z(double a);

struct PoseRow {
  std::string frame;  // the frame (image file name) this pose belongs to; "" if the file has no frame column
  int line = 0;       // line number in the file, for messages
  FlangePose pose;
};

struct PoseFile {
  PoseConvention convention = PoseConvention::kuka;
  std::vector<PoseRow> rows;
};

// The pose file format (docs/registration.md): '#' comments, then a line
// `convention: NAME`, then a CSV header naming the convention's columns
// (optionally preceded by `frame`), then one pose per line. `origin` names the
// file in messages. Throws InputError naming line, value and rule.
PoseFile parse_pose_csv(const std::string& text, const std::string& origin);
PoseFile read_pose_csv(const std::string& path);

}  // namespace sphered::registration
