#pragma once
// The accuracy experiments of the paper, re-run on sphered's own simulator.
// Evaluation code: it reads the renderer's ground truth to score results and
// is never linked into a measurement decision. Shared by the accuracy tests
// (tests/eval) and tools/accuracy-report, so both report the same numbers.
#include <cstdint>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/enum_names.hpp"
#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"

namespace sphered::eval {

enum class EdgeMethod {
  pixel_contour,     // plain OpenCV: Otsu threshold, findContours, fitEllipse
  classic_zernike,   // Ghosal step model, 7x7
  improved_zernike,  // the paper's 7x7 + 9x9 operator with sphered's ramp correction
};
inline constexpr EnumTable<EdgeMethod, 3> kEdgeMethodNames{{{EdgeMethod::pixel_contour, "pixel contour (OpenCV)"},
                                                            {EdgeMethod::classic_zernike, "classic Zernike"},
                                                            {EdgeMethod::improved_zernike, "improved Zernike"}}};
const char* to_string(EdgeMethod m);

// Measured ellipse (centre, axes) in an image without a camera model.
std::optional<Ellipse> measure_ellipse(const cv::Mat& gray, EdgeMethod method);

// ---- The paper's ellipse-centre protocol ---------------------------------
struct EllipseProtocol {
  int image_size = 140;             // 140 or 280 (square), centre at size/2
  double a = 45, b = 30;            // semi-axes (the paper does not give them; scaled with the image)
  int blur_ksize = 5;               // 5x5 Gaussian, OpenCV's default sigma for it
  std::vector<double> salt_pepper;  // densities to cycle through (empty = none)
  int offsets_per_angle = 4;        // random sub-pixel centre offsets per rotation
  std::uint64_t seed = 1;
};
struct CentreSample {
  double angle_deg = 0, density = 0, dx = 0, dy = 0;  // measured - true
  bool ok = false;
};
struct AxisStats {
  double mean_x = 0, mean_y = 0, max_x = 0, max_y = 0;  // of |error|
  int n = 0, failed = 0;
  std::vector<CentreSample> samples;
};
AxisStats ellipse_centre_protocol(const EllipseProtocol& p, EdgeMethod method);

// ---- The paper's distance experiment ---------------------------------------
struct StepExperiment {
  CameraModel camera;                   // render and measure with the same calibration
  std::vector<cv::Vec3d> positions_mm;  // consecutive sphere centres
  double radius_mm = 14;
  sim::Look look = sim::Look::bright;
  double blur_sigma_px = 1.2;
  double noise_sigma = 2;
  std::uint64_t seed = 1;
};
struct StepStats {
  std::vector<double> step_error_mm;      // |measured step| - true step, per consecutive pair
  std::vector<double> position_error_mm;  // |measured X - true X| per frame
  double mean_abs_step = 0, max_abs_step = 0, sum_abs_step = 0, max_position = 0, mean_position = 0;
  int failed = 0;  // frames without exactly one valid sphere
};
// The paper's group: `frames` positions `step_mm` apart along `dir` from `start`.
std::vector<cv::Vec3d> stage_positions(cv::Vec3d start_mm, cv::Vec3d dir, double step_mm, int frames);
StepStats distance_experiment(const StepExperiment& e, EdgeMethod method, CenterMethod center);

// ---- Several spheres in one frame ----------------------------------------
struct MultiSphereExperiment {
  CameraModel camera;
  std::vector<cv::Vec3d> centres_mm;
  double radius_mm = 14;
  sim::Look look = sim::Look::lambert;
  double blur_sigma_px = 1.0;
  double noise_sigma = 2;
  std::uint64_t seed = 1;
};
struct MultiSphereStats {
  double max_distance_error_mm = 0, mean_distance_error_mm = 0, max_position_error_mm = 0, mean_position_error_mm = 0;
  int pairs = 0;
  bool all_found = false;
  // Per sphere: fitted minus true silhouette size ((a + b) / 2, px) and range error (|X| - |X true|, mm).
  std::vector<double> size_errors_px, range_errors_mm;
};
MultiSphereStats multi_sphere_experiment(const MultiSphereExperiment& e, EdgeMethod method, CenterMethod center);

// The same scene under `draws` further noise seeds (e.seed + 1000 k, k = 1..draws),
// pooled: one frame of a few pairs is a small sample.
struct MultiSeedStats {
  int draws = 0, frames_found = 0;  // frames in which every sphere was found (only those are pooled)
  int pairs = 0;
  double mean_distance_error_mm = 0, max_distance_error_mm = 0;
  double mean_position_error_mm = 0;                    // mean over the frames of each frame's mean
  std::vector<double> size_errors_px, range_errors_mm;  // every sphere of every frame
};
MultiSeedStats multi_sphere_over_seeds(const MultiSphereExperiment& e, int draws, EdgeMethod method,
                                       CenterMethod center);

// ---- The scenes the tests and accuracy-report share ----------------------
// The paper's ellipse protocol at 140 or 280 px (semi-axes 45x30 scaled).
EllipseProtocol paper_ellipse_protocol(int image_size, std::uint64_t seed);
// The paper's camera and sphere (r0 14 mm, blur 1.2 px, noise 2) at `positions`.
StepExperiment paper_step_experiment(std::vector<cv::Vec3d> positions, std::uint64_t seed);
// Sphere centres at range z whose images sit near the four image corners.
std::vector<cv::Vec3d> corner_positions(const CameraModel& cam, double z_mm);
// Three spheres spread over the frame at about range z, paper camera.
MultiSphereExperiment three_sphere_scene(sim::Look look, double z_mm);

// The plain OpenCV pipeline (pixel_contour) on a frame of `cam`: the 3D centres
// (cone method) of every blob it fits, ordered by u. A peer in the envelope report.
std::vector<cv::Vec3d> plain_opencv_centres(const cv::Mat& gray, const CameraModel& cam, double radius_mm);

// The pipeline parameters each method is run with (defaults otherwise).
PipelineParams params_for(EdgeMethod method, CenterMethod center, double radius_mm);

}  // namespace sphered::eval
