#pragma once
// camera.* keys of the simulator backend (src/capture/sim/). Each field's
// comment names its config key.
#include <string>

#include <opencv2/core.hpp>

#include "sim/renderer.hpp"
#include "sphered/enum_names.hpp"

namespace sphered {
class ConfigSection;

enum class MotionKind { still, linear, circular };
inline constexpr EnumTable<MotionKind, 3> kMotionKindNames{
    {{MotionKind::still, "static"}, {MotionKind::linear, "linear"}, {MotionKind::circular, "circular"}}};

struct SimMotion {
  MotionKind kind = MotionKind::still;  // camera.sim.motion.kind: static | linear | circular
  cv::Vec3d velocity_mm_s{0, 0, 0};     // camera.sim.motion.velocity_mm_s (linear)
  double radius_mm = 0;                 // camera.sim.motion.radius_mm (circular, in the x-y plane)
  double period_s = 10;                 // camera.sim.motion.period_s (circular)
  double travel_mm = 0;                 // camera.sim.motion.travel_mm (linear: bounce within +-travel; 0 = unbounded)
};

struct SimConfig {
  // camera.sim.{image_size, look, background, foreground, lambert_ambient, blur_sigma_px,
  // noise_sigma, salt_pepper, seed, supersample, spheres[].center_mm, spheres[].radius_mm}.
  // A sphere radius of 0 means "camera.sim.radius_mm, else sphere.radius_mm"; the
  // daemon fills it in (resolve_sim_radius) before the source starts.
  sim::SceneSpec scene;
  SimMotion motion;                  // camera.sim.motion
  bool use_own_calibration = false;  // true when camera.sim.calibration was given
  std::string truth_jsonl;           // camera.sim.truth_jsonl: ground truth per frame, JSON Lines ("" = off)
};

// Reads camera.sim; `calibration` is the daemon's (the sim renders with it
// unless camera.sim.calibration overrides), `sphere_radius_mm` the default radius.
void parse_sim_config(ConfigSection& sim, const CameraModel& calibration, double sphere_radius_mm, SimConfig& out);

}  // namespace sphered
