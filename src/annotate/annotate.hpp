#pragma once
// Draws a Measurement over its frame: each sphere's fitted ellipse, corrected
// centre, id, sigma, valid / invalid with the reason, the accepted edge points,
// the blobs that were rejected and why, a legend and the frame's status line.
// The one drawing module: `sphered --replay DIR --annotate OUTDIR`, the status
// page's /frame.jpg?annotated=1 and the tests all call annotate_frame().
//
// Threading: pure functions of their arguments; any thread. They allocate the
// output image, so callers on the measurement thread should not use them (the
// status page draws on its own threads from the published snapshot).
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "sphered/measurement.hpp"

namespace sphered {

struct AnnotateOptions {
  // Output width in pixels (0 = the frame's own size). The frame is scaled
  // first and the overlay drawn at the output resolution, so text stays legible
  // on a downscaled image and a small JPEG costs little to make.
  int width = 0;
  bool edge_points = true;  // draw SphereResult::edge_px (when the Pipeline collected them)
  bool legend = true;
};

// The sphere's 3D 1-sigma uncertainty in mm (SphereResult::sigma_3d_mm, issue
// #11), when the measurement has one; nullopt (drawn and shown as "n/a") for a
// sphere rejected before its uncertainty was computed. The one place the
// drawings, the page and /status.json read sigma from.
std::optional<double> sphere_sigma_mm(const SphereResult& r);

// One line describing the frame: sequence, name, status, spheres valid / found,
// processing time, error text.
std::string frame_status_line(const Measurement& m);

// BGR image of `gray` (CV_8UC1; empty gives a black placeholder of the
// calibration's size or 640x480 with the status line) with the overlay.
// `camera` maps the fits (undistorted pixels) back onto the raw, distorted
// frame; without it they are drawn as they are.
cv::Mat annotate_frame(const cv::Mat& gray, const Measurement& m, const CameraModel* camera,
                       const AnnotateOptions& options = {});

}  // namespace sphered
