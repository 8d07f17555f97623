#pragma once
// The "gradient-maximum prototype" of issue #11, a peer for the envelope
// table: pixel contour (Otsu threshold, findContours) -> cv::fitEllipse ->
// along the ellipse's normals, the sub-pixel maximum of the grey-level
// gradient -> undistorted points -> double-precision robust ellipse fit ->
// cone solution. No Zernike moments, no blur or curvature model. Pure;
// thread-safe.
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"

namespace sphered::tools {

// 3D centres (mm) of every sphere-sized blob of `gray` (8-bit).
std::vector<cv::Vec3d> gradient_maximum_spheres(const cv::Mat& gray, const CameraModel& cam, double radius_mm);

}  // namespace sphered::tools
