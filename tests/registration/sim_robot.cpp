#include "sim_robot.hpp"

#include <cmath>

#include <Eigen/Geometry>

namespace sim_robot {

using sphered::registration::exp_so3;

namespace {

Eigen::Vector3d gauss3(std::mt19937& rng, double s) {
  std::normal_distribution<double> g(0, s);
  return {g(rng), g(rng), g(rng)};
}

}  // namespace

Cell default_cell() {
  Cell c;
  // A camera about 1.6 m from the base origin, looking down and back at the
  // robot's work area: its optical axis (camera z) points roughly at -x, -z of the base.
  c.R = (Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.1).normalized()) *
         Eigen::AngleAxisd(-2.2, Eigen::Vector3d::UnitY()))
            .toRotationMatrix();
  c.t_mm = Eigen::Vector3d(1450, -230, 980);
  c.offset_mm = Eigen::Vector3d(12.5, -8, 95);  // a sphere on a 95 mm stem, slightly off the flange axis
  return c;
}

std::vector<sphered::registration::Observation> observe(const Cell& cell, int n, const Noise& noise,
                                                        const PoseSpread& spread, std::mt19937& rng,
                                                        std::vector<Eigen::Vector3d>* true_cam) {
  std::uniform_real_distribution<double> u(-1, 1), uz(spread.zmin_mm, spread.zmax_mm);
  // Nominal flange orientation: the stem (flange z) points at the camera.
  const Eigen::Matrix3d nominal = cell.R * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  std::vector<sphered::registration::Observation> obs;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d c(spread.x_mm * u(rng), spread.y_mm * u(rng), uz(rng));
    if (true_cam) true_cam->push_back(c);
    Eigen::Vector3d axis;
    if (spread.single_axis) {
      axis = Eigen::Vector3d::UnitZ() * u(rng);
    } else {
      do axis = Eigen::Vector3d(u(rng), u(rng), u(rng));
      while (axis.norm() > 1);
    }
    const Eigen::Matrix3d Ri = nominal * exp_so3(axis * spread.tilt_deg * M_PI / 180);
    const Eigen::Vector3d ti = cell.R * c + cell.t_mm - Ri * cell.offset_mm;
    sphered::registration::Observation o;
    o.label = "pose" + std::to_string(i);
    o.flange.R = Ri * exp_so3(gauss3(rng, noise.robot_deg * M_PI / 180));
    o.flange.t_mm = ti + gauss3(rng, noise.robot_mm);
    std::normal_distribution<double> gxy(0, noise.cam_xy_mm), gz(0, noise.cam_z_mm);
    o.sphere_cam_mm = c + Eigen::Vector3d(gxy(rng), gxy(rng), gz(rng));
    o.sphere_cov_mm2 = Eigen::Vector3d(noise.cam_xy_mm * noise.cam_xy_mm, noise.cam_xy_mm * noise.cam_xy_mm,
                                       noise.cam_z_mm * noise.cam_z_mm)
                           .asDiagonal();
    obs.push_back(o);
  }
  return obs;
}

Eigen::Vector3d rotation_error(const Eigen::Matrix3d& R_true, const Eigen::Matrix3d& R_est) {
  const Eigen::AngleAxisd aa(R_true * R_est.transpose());
  return aa.axis() * aa.angle();
}

}  // namespace sim_robot
