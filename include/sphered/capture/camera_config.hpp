#pragma once
// camera.* keys: which frame source to run and its settings. Each field's
// comment names its config key. Owned by the capture layer.
#include <cstdint>
#include <string>
#include <vector>

#include "sphered/camera_model.hpp"
#include "sphered/sim/renderer.hpp"

namespace sphered {
class ConfigSection;

struct AravisConfig {
  std::string device;               // camera.device: device id, serial or IP ("" = first found)
  int roi_x = 0, roi_y = 0;         // camera.roi: [x, y, width, height]; width/height 0 = full sensor
  int roi_width = 0, roi_height = 0;
  double exposure_us = 10000;       // camera.exposure_us
  double gain_db = 0;               // camera.gain_db
  double frame_rate_hz = 25;        // camera.frame_rate_hz (free-run)
  std::string trigger = "free_run"; // camera.trigger: free_run | software | line
  std::string trigger_line = "Line0";  // camera.trigger_line (trigger: line)
  int buffer_count = 8;             // camera.buffer_count
  int packet_size = 0;              // camera.gige.packet_size: 0 = auto-negotiate
  int packet_timeout_ms = 20;       // camera.gige.packet_timeout_ms
  int frame_retention_ms = 200;     // camera.gige.frame_retention_ms
  int socket_buffer_bytes = 0;      // camera.gige.socket_buffer_bytes: 0 = auto
};

struct V4l2Config {
  std::string device = "/dev/video0";  // camera.device
  int width = 0, height = 0;           // camera.roi width/height (0 = driver default)
  double frame_rate_hz = 25;           // camera.frame_rate_hz
  int buffer_count = 4;                // camera.buffer_count
};

struct SimMotion {
  std::string kind = "static";      // camera.sim.motion.kind: static | linear | circular
  cv::Vec3d velocity_mm_s{0, 0, 0}; // camera.sim.motion.velocity_mm_s (linear)
  double radius_mm = 0;             // camera.sim.motion.radius_mm (circular, in the x-y plane)
  double period_s = 10;             // camera.sim.motion.period_s (circular)
  double travel_mm = 0;             // camera.sim.motion.travel_mm (linear: bounce within +-travel; 0 = unbounded)
};

struct SimConfig {
  sim::SceneSpec scene;             // camera.sim.{spheres, look, blur_sigma_px, noise_sigma, ...}
  SimMotion motion;                 // camera.sim.motion
  bool use_own_calibration = false; // true when camera.sim.calibration was given
};

struct FolderConfig {
  std::string path;                 // camera.folder.path
  bool loop = true;                 // camera.folder.loop
};

struct CameraConfig {
  std::string backend = "sim";      // camera.backend: aravis | v4l2 | sim | folder
  double fps = 25;                  // camera.fps (sim / folder pacing)
  int frame_timeout_ms = 2000;      // camera.frame_timeout_ms: no frame for this long = stalled
  int reopen_after_ms = 5000;       // camera.reopen_after_ms: stalled this long = reopen
  int reconnect_backoff_max_ms = 10000;  // camera.reconnect_backoff_max_ms
  AravisConfig aravis;
  V4l2Config v4l2;
  SimConfig sim;
  FolderConfig folder;
};

// Reads the camera section; `calibration` is the daemon's calibration (the sim
// renders with it unless camera.sim.calibration overrides).
CameraConfig parse_camera_config(ConfigSection& camera, const CameraModel& calibration);

}  // namespace sphered
