#pragma once
// The simulator renderer: exact synthetic frames with analytic ground truth.
// Ground truth is for checking only; nothing in the measurement path reads it.
// Pure functions (deterministic for a given seed); thread-safe.
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "sphered/measure/conic_fit.hpp"

namespace sphered::sim {

enum class Look {
  bright,   // flat bright sphere on a dark background
  backlit,  // dark sphere on a bright background
  lambert,  // Lambert-shaded sphere lit from the camera: contrast drops toward the limb
};
const char* to_string(Look l);

struct SphereSpec {
  cv::Vec3d center_mm;   // camera frame, x right, y down, z forward
  double radius_mm = 14.0;
};

struct NoiseSpec {
  double gaussian_sigma = 0;       // grey levels
  double salt_pepper_density = 0;  // fraction of pixels set to 0 or 255
  std::uint64_t seed = 1;
};

struct SceneSpec {
  CameraModel camera;              // intrinsics + distortion used to render
  cv::Size size{2592, 1944};
  std::vector<SphereSpec> spheres;
  Look look = Look::bright;
  double background = 20;          // grey level
  double foreground = 200;         // sphere level (bright/backlit: flat; lambert: at the disk centre)
  double lambert_ambient = 0.35;   // lambert: fraction of contrast kept at the silhouette
  double blur_sigma_px = 0;        // Gaussian PSF sigma, pixels (0 = none)
  NoiseSpec noise;
  int supersample = 16;            // per-axis samples in boundary pixels
};

struct SphereTruth {
  cv::Vec3d center_mm;
  double radius_mm = 0;
  cv::Point2d projected_center_px;    // pinhole projection of the centre, undistorted px
  cv::Point2d projected_center_distorted_px;
  Ellipse ellipse_undistorted;        // exact silhouette ellipse, undistorted px
  cv::Rect bbox;                      // distorted-image bounding box of the silhouette
  bool fully_visible = true;          // silhouette (plus blur margin) inside the frame
};

struct RenderedFrame {
  cv::Mat image;                      // CV_8UC1
  std::vector<SphereTruth> truth;
};

RenderedFrame render_spheres(const SceneSpec& scene);
// Same scene into a caller-owned float buffer before quantisation (tests).
cv::Mat render_spheres_float(const SceneSpec& scene, std::vector<SphereTruth>* truth = nullptr);

// The paper's plain-ellipse test images (no camera): a filled ellipse with
// exact area coverage, then an optional k x k Gaussian blur (cv::GaussianBlur
// with sigma 0, as the paper's 5 x 5 blur) and noise.
struct EllipseImageSpec {
  cv::Size size{140, 140};
  Ellipse ellipse;                 // centre, semi-axes, angle: the truth
  double background = 20, foreground = 200;
  int blur_ksize = 5;              // 0 = no blur
  double blur_sigma = 0;           // 0 = OpenCV's default for the kernel size
  NoiseSpec noise;
  int supersample = 16;
};
cv::Mat render_ellipse_image(const EllipseImageSpec& spec);

}  // namespace sphered::sim
