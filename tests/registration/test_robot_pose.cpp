// Each robot convention against a case computed by hand from the definition
// (the expected matrices are written out, not computed by the code under test).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "registration/robot_pose.hpp"

using namespace sphered::registration;

namespace {

void expect_matrix(const Eigen::Matrix3d& got, const Eigen::Matrix3d& want, double tol = 1e-12) {
  EXPECT_LT((got - want).cwiseAbs().maxCoeff(), tol) << "got\n" << got << "\nwant\n" << want;
}

// The cyclic permutation x -> y, y -> z, z -> x: the rotation by 120 deg about
// (1, 1, 1)/sqrt(3). Columns are the images of the base axes:
// R e_x = e_y, R e_y = e_z, R e_z = e_x.
Eigen::Matrix3d cyclic() {
  Eigen::Matrix3d m;
  m << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  return m;
}

FlangePose pose(PoseConvention c, std::vector<double> v) { return to_flange_pose(c, v); }

}  // namespace

TEST(RobotPose, ElementaryRotationsAreActiveAndRightHanded) {
  // Rz(90): x -> y, y -> -x.
  Eigen::Matrix3d rz;
  rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  expect_matrix(rot_z(M_PI / 2), rz);
  // Rx(90): y -> z, z -> -y.
  Eigen::Matrix3d rx;
  rx << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  expect_matrix(rot_x(M_PI / 2), rx);
  // Ry(90): z -> x, x -> -z.
  Eigen::Matrix3d ry;
  ry << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  expect_matrix(rot_y(M_PI / 2), ry);
}

TEST(RobotPose, KukaABCIsZYXInDegrees) {
  // A = 90, C = 90: R = Rz(90) Rx(90). Rx(90) takes y to z and z to -y, then
  // Rz(90) takes x to y and leaves z: x -> y, y -> z, z -> -y -> x. The cyclic permutation.
  const FlangePose p = pose(PoseConvention::kuka, {100, -20, 300.5, 90, 0, 90});
  expect_matrix(p.R, cyclic());
  EXPECT_EQ(p.t_mm, Eigen::Vector3d(100, -20, 300.5));
  // A = 90, B = 90: R = Rz(90) Ry(90) = [[0,-1,0],[1,0,0],[0,0,1]] [[0,0,1],[0,1,0],[-1,0,0]]
  //                                   = [[0,-1,0],[0,0,1],[-1,0,0]].
  Eigen::Matrix3d want;
  want << 0, -1, 0, 0, 0, 1, -1, 0, 0;
  expect_matrix(pose(PoseConvention::kuka, {0, 0, 0, 90, 90, 0}).R, want);
  // A general case, entry by entry from Rz(A) Ry(B) Rx(C) with A = 30, B = 20, C = 10:
  // r00 = cA cB, r01 = cA sB sC - sA cC, r02 = cA sB cC + sA sC,
  // r10 = sA cB, r11 = sA sB sC + cA cC, r12 = sA sB cC - cA sC,
  // r20 = -sB,   r21 = cB sC,            r22 = cB cC.
  const double d = M_PI / 180, cA = std::cos(30 * d), sA = std::sin(30 * d), cB = std::cos(20 * d),
               sB = std::sin(20 * d), cC = std::cos(10 * d), sC = std::sin(10 * d);
  want << cA * cB, cA * sB * sC - sA * cC, cA * sB * cC + sA * sC, sA * cB, sA * sB * sC + cA * cC,
      sA * sB * cC - cA * sC, -sB, cB * sC, cB * cC;
  expect_matrix(pose(PoseConvention::kuka, {0, 0, 0, 30, 20, 10}).R, want);
}

TEST(RobotPose, FanucWPRIsFixedXYZ) {
  // W = 90 (about x first), R = 90 (about z last): Rz(90) Rx(90) = the cyclic permutation,
  // the same matrix as KUKA A = 90, C = 90 (W plays C's role, R plays A's).
  const FlangePose p = pose(PoseConvention::fanuc, {1, 2, 3, 90, 0, 90});
  expect_matrix(p.R, cyclic());
  EXPECT_EQ(p.t_mm, Eigen::Vector3d(1, 2, 3));
  // W = 10, P = 20, R = 30 equals KUKA A = 30, B = 20, C = 10.
  expect_matrix(pose(PoseConvention::fanuc, {0, 0, 0, 10, 20, 30}).R,
                pose(PoseConvention::kuka, {0, 0, 0, 30, 20, 10}).R);
  // Only W: a rotation about x. W = 90: y -> z.
  Eigen::Matrix3d rx;
  rx << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  expect_matrix(pose(PoseConvention::fanuc, {0, 0, 0, 90, 0, 0}).R, rx);
}

TEST(RobotPose, AbbQuaternionIsWXYZ) {
  // q = (cos 60, sin 60 (1,1,1)/sqrt 3) = (0.5, 0.5, 0.5, 0.5): 120 deg about (1,1,1), the cyclic permutation.
  const FlangePose p = pose(PoseConvention::abb, {10, 20, 30, 0.5, 0.5, 0.5, 0.5});
  expect_matrix(p.R, cyclic());
  EXPECT_EQ(p.t_mm, Eigen::Vector3d(10, 20, 30));
  // q = (cos 45, 0, 0, sin 45): Rz(90). If q1 were read as x this would be a rotation about x by 180.
  Eigen::Matrix3d rz;
  rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  expect_matrix(pose(PoseConvention::abb, {0, 0, 0, std::sqrt(0.5), 0, 0, std::sqrt(0.5)}).R, rz, 1e-12);
  // Not a unit quaternion: refused, not normalised silently.
  EXPECT_THROW(pose(PoseConvention::abb, {0, 0, 0, 1, 1, 0, 0}), InputError);
}

TEST(RobotPose, UrRotationVectorInMetresAndRadians) {
  // (rx, ry, rz) = (2 pi / 3) (1,1,1)/sqrt 3: 120 deg about (1,1,1), the cyclic permutation.
  const double k = 2 * M_PI / 3 / std::sqrt(3.0);
  const FlangePose p = pose(PoseConvention::ur, {0.1, -0.25, 0.5, k, k, k});
  expect_matrix(p.R, cyclic(), 1e-12);
  EXPECT_NEAR((p.t_mm - Eigen::Vector3d(100, -250, 500)).norm(), 0, 1e-9);  // metres -> mm
  expect_matrix(pose(PoseConvention::ur, {0, 0, 0, 0, 0, 0}).R, Eigen::Matrix3d::Identity());
  // (0, 0, pi/2) = Rz(90).
  Eigen::Matrix3d rz;
  rz << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  expect_matrix(pose(PoseConvention::ur, {0, 0, 0, 0, 0, M_PI / 2}).R, rz, 1e-12);
}

TEST(PoseFile, ParsesConventionHeaderAndRows) {
  const std::string text =
      "# flange poses for cell 3\n"
      "convention: KUKA\n"
      "frame,X,Y,Z,A,B,C\n"
      "p00.png, 100, 0, 500, 90, 0, 90\n"
      "\n"
      "p01.png,110.5,1,501,0,0,0\n";
  const PoseFile f = parse_pose_csv(text, "poses.csv");
  EXPECT_EQ(f.convention, PoseConvention::kuka);
  ASSERT_EQ(f.rows.size(), 2u);
  EXPECT_EQ(f.rows[0].frame, "p00.png");
  EXPECT_EQ(f.rows[1].line, 6);
  expect_matrix(f.rows[0].pose.R, cyclic());
  // Without a frame column the rows match the measurements by order.
  const PoseFile g = parse_pose_csv("convention: ur\nx,y,z,rx,ry,rz\n0.1,0.2,0.3,0,0,0\n", "u.csv");
  EXPECT_EQ(g.rows[0].frame, "");
  EXPECT_NEAR(g.rows[0].pose.t_mm.z(), 300, 1e-12);
}

TEST(PoseFile, BadInputNamesTheProblem) {
  auto msg = [](const std::string& text) {
    try {
      parse_pose_csv(text, "poses.csv");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("<no error>");
  };
  EXPECT_NE(msg("convention: staubli\nX,Y,Z,A,B,C\n")
                .find("convention 'staubli' is unknown: must be one of kuka | abb | fanuc | ur"),
            std::string::npos)
      << msg("convention: staubli\n");
  EXPECT_NE(
      msg("X,Y,Z,A,B,C\n1,2,3,4,5,6\n").find("poses.csv:1: 'X,Y,Z,A,B,C': the first line must be 'convention: NAME'"),
      std::string::npos);
  EXPECT_NE(msg("convention: kuka\nX,Y,Z,W,P,R\n").find("does not match convention kuka: must be 'frame,X,Y,Z,A,B,C'"),
            std::string::npos);
  EXPECT_NE(
      msg("convention: kuka\nX,Y,Z,A,B,C\n1,2,3,4,5\n").find("poses.csv:3: '1,2,3,4,5': 5 columns, the header has 6"),
      std::string::npos);
  EXPECT_NE(msg("convention: kuka\nX,Y,Z,A,B,C\n1,2,3,4,5,x6\n").find("column C = 'x6': must be a finite number"),
            std::string::npos);
  EXPECT_NE(
      msg("convention: abb\nx,y,z,q1,q2,q3,q4\n1,2,3,1,1,0,0\n").find("poses.csv:3: quaternion q1..q4 has norm 1.414"),
      std::string::npos);
  EXPECT_NE(msg("# nothing\n").find("no 'convention: NAME' line"), std::string::npos);
}

TEST(RobotPose, InverseConversionRoundTrips) {
  for (auto c : {PoseConvention::kuka, PoseConvention::abb, PoseConvention::fanuc, PoseConvention::ur}) {
    FlangePose p;
    p.R = rot_z(0.7) * rot_y(-0.4) * rot_x(2.5);
    p.t_mm = Eigen::Vector3d(1200.5, -300.25, 845);
    const auto v = from_flange_pose(c, p);
    const FlangePose q = to_flange_pose(c, v);
    EXPECT_LT((q.R - p.R).cwiseAbs().maxCoeff(), 1e-12) << enum_name(kPoseConventionNames, c);
    EXPECT_LT((q.t_mm - p.t_mm).norm(), 1e-9);
  }
  // KUKA A, B, C of Rz(30) Ry(20) Rx(10) are 30, 20, 10.
  FlangePose p;
  p.R = rot_z(30 * M_PI / 180) * rot_y(20 * M_PI / 180) * rot_x(10 * M_PI / 180);
  const auto v = from_flange_pose(PoseConvention::kuka, p);
  EXPECT_NEAR(v[3], 30, 1e-12);
  EXPECT_NEAR(v[4], 20, 1e-12);
  EXPECT_NEAR(v[5], 10, 1e-12);
}
