#pragma once
// camera.* keys: which frame source to run and its settings. Each field's
// comment names its config key. Owned by the capture layer.
//
// Each backend folder owns its keys and their parser (capture/<backend>/
// <backend>_config.hpp); this file holds the keys every backend shares and
// calls every backend's parser, so that a config is valid or not whatever
// camera.backend says. Hardware keys (device, roi, exposure_us, ...) sit
// directly under camera: and are shared by the aravis and v4l2 backends.
#include <cstdint>
#include <string>
#include <vector>

#include "capture/aravis/aravis_config.hpp"
#include "capture/folder/folder_config.hpp"
#include "capture/sim/sim_config.hpp"
#include "capture/v4l2/v4l2_config.hpp"
#include "sphered/camera_model.hpp"
#include "sphered/enum_names.hpp"

namespace sphered {
class ConfigSection;

enum class Backend { aravis, v4l2, sim, folder };
inline constexpr EnumTable<Backend, 4> kBackendNames{
    {{Backend::aravis, "aravis"}, {Backend::v4l2, "v4l2"}, {Backend::sim, "sim"}, {Backend::folder, "folder"}}};

struct CameraConfig {
  Backend backend = Backend::sim;        // camera.backend: aravis | v4l2 | sim | folder
  double fps = 25;                       // camera.fps (sim / folder pacing; default for camera.frame_rate_hz)
  int frame_timeout_ms = 2000;           // camera.frame_timeout_ms: no frame for this long = stalled
  int reopen_after_ms = 5000;            // camera.reopen_after_ms: stalled this long = reopen
  int reconnect_backoff_max_ms = 10000;  // camera.reconnect_backoff_max_ms
  AravisConfig aravis;
  V4l2Config v4l2;
  SimConfig sim;
  FolderConfig folder;
};

// Reads the camera section; `calibration` is the daemon's calibration (the sim
// renders with it unless camera.sim.calibration overrides). `sphere_radius_mm`
// (sphere.radius_mm, when the caller has parsed it) is the default sim sphere
// radius; 0 leaves unspecified radii at 0 for resolve_sim_radius().
CameraConfig parse_camera_config(ConfigSection& camera, const CameraModel& calibration, double sphere_radius_mm = 0);

// Gives every sim sphere without a radius `sphere_radius_mm` (sphere.radius_mm).
void resolve_sim_radius(CameraConfig& cfg, double sphere_radius_mm);

}  // namespace sphered
