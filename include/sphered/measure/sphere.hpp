#pragma once
// Sphere geometry: from the image conic of a sphere's silhouette (undistorted
// pixel coordinates) to the projected sphere centre and the 3D centre.
// Camera frame: x right, y down, z forward, millimetres. Pure; thread-safe.
#include <span>
#include <string>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "sphered/measure/conic_fit.hpp"

namespace sphered {

enum class CenterMethod {
  ellipse_centre,  // no eccentricity correction: the ray through the ellipse centre
  vieta,           // the paper's line / Vieta construction (eq. 12-14)
  cone,            // closed-form eigen-decomposition of Q = K^T C K
  tangent,         // least-squares fit of X to the tangent rays of the edge points
};
const char* to_string(CenterMethod m);

struct SphereSolution {
  bool ok = false;
  std::string reason;
  cv::Point2d center_px;     // projected sphere centre, undistorted pixels
  cv::Vec3d position_mm;     // sphere centre in the camera frame
  double range_mm = 0;       // |position|
  double half_angle_rad = 0; // cone half-angle theta
};

SphereSolution solve_sphere_cone(const Conic& conic_px, const CameraModel& cam, double radius_mm);
SphereSolution solve_sphere_vieta(const Conic& conic_px, const CameraModel& cam, double radius_mm);
// Ray through the ellipse centre, range from the cone solution: isolates the
// eccentricity error (what "before correction" means in tests and reports).
SphereSolution solve_sphere_uncorrected(const Conic& conic_px, const CameraModel& cam, double radius_mm);
// edge_undist_px: undistorted edge points; `initial` seeds the iteration.
SphereSolution solve_sphere_tangent(std::span<const cv::Point2d> edge_undist_px, const CameraModel& cam,
                                    double radius_mm, const cv::Vec3d& initial_mm);
SphereSolution solve_sphere(CenterMethod m, const Conic& conic_px, std::span<const cv::Point2d> edge_undist_px,
                            const CameraModel& cam, double radius_mm);

// Forward model (for tests and the simulator): the exact image conic, in
// undistorted pixels, of a sphere at X (mm) with radius R.
Conic sphere_image_conic(const cv::Vec3d& X_mm, double radius_mm, const CameraModel& cam);
// Projected centre (pinhole, undistorted pixels).
cv::Point2d project_undistorted(const cv::Vec3d& X_mm, const CameraModel& cam);

double sphere_distance_mm(const cv::Vec3d& a, const cv::Vec3d& b);

}  // namespace sphered
