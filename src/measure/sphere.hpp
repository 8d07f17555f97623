#pragma once
// Sphere geometry: from the image conic of a sphere's silhouette (undistorted
// pixel coordinates) to the projected sphere centre and the 3D centre.
// Camera frame: x right, y down, z forward, millimetres. Pure; thread-safe.
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "sphered/enum_names.hpp"
#include "sphered/camera_model.hpp"
#include "measure/conic_fit.hpp"

namespace sphered {

enum class CenterMethod {
  ellipse_centre,  // no eccentricity correction: the ray through the ellipse centre
  vieta,           // the paper's line / Vieta construction (eq. 12-14)
  cone,            // closed-form eigen-decomposition of Q = K^T C K
  tangent,         // least-squares fit of X to the tangent rays of the edge points
};
// geometry.center_method
inline constexpr EnumTable<CenterMethod, 4> kCenterMethodNames{{{CenterMethod::cone, "cone"},
                                                                {CenterMethod::vieta, "vieta"},
                                                                {CenterMethod::tangent, "tangent"},
                                                                {CenterMethod::ellipse_centre, "ellipse_centre"}}};
const char* to_string(CenterMethod m);
std::optional<CenterMethod> center_method_from_string(std::string_view s);  // inverse of to_string

struct SphereSolution {
  bool ok = false;
  std::string reason;
  cv::Point2d center_px;      // projected sphere centre, undistorted pixels
  cv::Vec3d position_mm;      // sphere centre in the camera frame
  double range_mm = 0;        // |position|
  double half_angle_rad = 0;  // cone half-angle theta
};

// All solvers: conic_px in undistorted pixels (any scale/sign), radius > 0.
// Never throw; ok = false with a reason for input that is not the image of a
// sphere in front of the camera.
//
// Closed form from the whole conic: Q = K^T C K ~ (|X|^2 - R^2) I - X X^T; the
// eigenvector of the distinct-sign eigenvalue is the centre ray, sin^2 theta =
// |l_axis| / (|l_axis| + mean |l_other|), range = R / sin theta.
SphereSolution solve_sphere_cone(const Conic& conic_px, const CameraModel& cam, double radius_mm);
// The paper's construction (eq. 12-14) in normalised coordinates: the line
// through the principal point and the ellipse centre meets the conic at A1, A2
// (stable quadratic + Vieta); the centre ray bisects O_cA1 and O_cA2; theta is
// the angle between O_cA1 and the centre ray. The optical-axis case (centre at
// the principal point) and vertical lines need no special precision handling.
SphereSolution solve_sphere_vieta(const Conic& conic_px, const CameraModel& cam, double radius_mm);
// Ray through the ellipse centre, range from the cone solution: isolates the
// eccentricity error (what "before correction" means in tests and reports).
SphereSolution solve_sphere_uncorrected(const Conic& conic_px, const CameraModel& cam, double radius_mm);
// edge_undist_px: undistorted edge points; `initial` seeds the iteration.
// Gauss-Newton (with backtracking) on sum (|X - (n_i.X) n_i| - R)^2 over the
// unit rays n_i through the edge points; ok = false if it does not converge.
// Uses the edge points directly, so it needs no ellipse model at all.
SphereSolution solve_sphere_tangent(std::span<const cv::Point2d> edge_undist_px, const CameraModel& cam,
                                    double radius_mm, const cv::Vec3d& initial_mm);
// Dispatch; `tangent` starts from the cone solution.
SphereSolution solve_sphere(CenterMethod m, const Conic& conic_px, std::span<const cv::Point2d> edge_undist_px,
                            const CameraModel& cam, double radius_mm);

// Forward model (for tests and the simulator): the exact image conic, in
// undistorted pixels, of a sphere at X (mm) with radius R (scaled A + C = 1):
// C = K^-T ((|X|^2 - R^2) I - X X^T) K^-1.
Conic sphere_image_conic(const cv::Vec3d& X_mm, double radius_mm, const CameraModel& cam);
// Projected centre (pinhole, undistorted pixels).
cv::Point2d project_undistorted(const cv::Vec3d& X_mm, const CameraModel& cam);

double sphere_distance_mm(const cv::Vec3d& a, const cv::Vec3d& b);

}  // namespace sphered
