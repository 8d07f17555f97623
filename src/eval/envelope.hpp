#pragma once
// The operating envelope of issue #11, as experiments: one condition (look,
// blur, contrast, noise, image radius, occlusion) rendered at random places
// over the whole frame of the paper's camera (lens distortion included, the
// corners too), measured by the pipeline and scored against the renderer's
// truth, with each sphere's reported 1-sigma, its Cramer-Rao bound and the
// plain OpenCV pipeline beside it. Evaluation code (tests/eval and
// tools/accuracy-report); the truth only scores, it never feeds a measurement.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"

namespace sphered::eval {

struct EnvelopeCondition {
  std::string name;  // table label, e.g. "blur 2.0 px"
  std::string axis;  // plot axis: "blur", "contrast", "noise", "radius", "look", "occlusion"
  double axis_value = 0;
  sim::Look look = sim::Look::bright;
  double background = 20;   // grey level (backlit: the renderer swaps the two levels)
  double foreground = 200;  // may exceed 255: the sphere saturates
  double lambert_ambient = 0.35;
  double blur_sigma_px = 1.0;
  double noise_sigma = 2.0;
  double image_radius_px = 60;  // the sphere's image radius (range from it)
  double radius_mm = 14;
  // Occlusion: a straight-edged object over one side of every sphere hiding
  // this share of its rim (0 = none), at grey level occluder_level.
  double occlusion = 0;
  double occluder_level = 0;
  // Highlight, vignetting, light gradient, dust speck (sim::NuisanceSpec;
  // default none). The bound column keeps the nominal levels: it ignores the
  // light the field takes away.
  sim::NuisanceSpec nuisance{};
  // A cluttered cell (sim/clutter.hpp, issue #16): a brick wall behind the
  // sphere, a bright floor from 0.37 x the image radius below its centre, the
  // sphere on a dark seat (its post below) and light from above (top_light).
  // One sphere a frame; `background` is then only the bound's level (the
  // wall's mean grey). The pipeline is told the range band an integrator
  // would configure, sphere.expected_range_mm = [0.7, 1.25] x the nominal
  // range (z: the corners of the paper camera's field hold z down to 0.81 x).
  bool cluttered = false;
  double top_light = 0.6;
  int frames = 6;
  int spheres_per_frame = 4;  // as many as fit without overlapping
  std::uint64_t seed = 1;
  // The frames' noise draws: 0 = from `seed`; another value gives the same
  // scenes (placement, occluders) under new noise, for Monte-Carlo runs of
  // one geometry (a cluttered cell's wall texture is drawn anew as well).
  std::uint64_t noise_seed = 0;
};

struct SphereOutcome {
  bool found = false, valid = false;
  std::string reason;
  double image_radius_px = 0, range_mm = 0, hidden_fraction = 0;
  double free_rim = 1;             // the pipeline's estimate (SphereResult::free_rim)
  cv::Vec3d error_mm, sigma_mm;    // measured - true; reported 1 sigma
  cv::Point2d error_px, sigma_px;  // corrected centre, undistorted px
  double error_3d_mm = 0;
  double bound_3d_mm = 0;          // Cramer-Rao RMS 3D error of this sphere's scene
  double opencv_error_3d_mm = -1;  // the plain OpenCV pipeline; < 0 = not found
  double peer_error_3d_mm = -1;    // the caller's peer (accuracy-report: gradient-maximum prototype)
};

struct EnvelopeStats {
  int spheres = 0, found = 0, valid = 0;
  double mean_3d_mm = 0, max_3d_mm = 0, rms_3d_mm = 0;   // valid spheres
  double bound_3d_mm = 0;                                // mean Cramer-Rao RMS 3D error
  double norm_rms = 0;                                   // RMS of error / sigma over x, y, z of the valid spheres
  double norm_rms_px = 0;                                // the same for u, v
  double within_3sigma = 0;                              // share of those |error| / sigma <= 3
  double opencv_mean_3d_mm = -1, opencv_max_3d_mm = -1;  // over the spheres it found
  int opencv_found = 0;
  double peer_mean_3d_mm = -1, peer_max_3d_mm = -1;
  int peer_found = 0;
};

// A peer method: 3D centres of every sphere it finds in a frame.
using PeerMethod = std::function<std::vector<cv::Vec3d>(const cv::Mat& gray, const CameraModel& cam, double radius_mm)>;

struct EnvelopeRun {
  EnvelopeCondition condition;
  std::vector<SphereOutcome> spheres;
  EnvelopeStats stats;
};

// Renders and measures one condition (deterministic for its seed). `params`
// are the pipeline's (defaults when null); `peer` is optional.
EnvelopeRun run_envelope_condition(const EnvelopeCondition& c, const PipelineParams* params = nullptr,
                                   const PeerMethod& peer = {});
EnvelopeStats summarise(const std::vector<SphereOutcome>& spheres);

// The rotated rectangle (distorted px) that hides `share` of the rim of a
// silhouette with centre c and radius rho: its edge is the chord at distance
// rho cos(pi share) from the centre, normal along `dir_rad`, reaching far out.
std::vector<cv::Point2d> occluder_for(cv::Point2d c, double rho, double share, double dir_rad);

// The conditions of issue #11's envelope that accuracy-report tabulates.
std::vector<EnvelopeCondition> envelope_conditions();

}  // namespace sphered::eval
