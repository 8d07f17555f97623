#pragma once
// Rigid targets in a simulated scene (issue #12): a target's spheres placed
// at a pose, and blobs that are not spheres (reflections) for the tests of
// target matching. Ground truth for tests and tools only. Pure functions.
#include <vector>

#include <opencv2/core.hpp>

#include "sim/renderer.hpp"

namespace sphered::sim {

// geometry_mm: sphere centres in target coordinates; the target at
// x_camera = R * x_target + t_mm. One SphereSpec per sphere, in order.
std::vector<SphereSpec> place_target(const std::vector<cv::Vec3d>& geometry_mm, const cv::Matx33d& R,
                                     const cv::Vec3d& t_mm, double radius_mm);

// Rotation Rz(about_view_deg) * Rx(tilt_x_deg) * Ry(tilt_y_deg): a target
// turned about the camera's view axis and tilted toward it.
cv::Matx33d view_rotation(double about_view_deg, double tilt_x_deg, double tilt_y_deg);

// A reflection: a bright elongated blob (ellipse of semi-axes a_px x b_px at
// angle_deg, grey level `level`), anti-aliased into scene.backdrop.image (made
// from the flat background first when empty). It is not a sphere; the
// measurement must reject it or at least never match it to a target.
void add_reflection(SceneSpec& scene, cv::Point2d center_px, double a_px, double b_px, double angle_deg, double level);

}  // namespace sphered::sim
