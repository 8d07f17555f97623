#pragma once
// camera.* keys: which frame source to run and its settings. Each field's
// comment names its config key. Owned by the capture layer.
//
// Hardware keys (device, roi, exposure_us, ...) sit directly under camera: and
// are shared by the aravis and v4l2 backends, so switching camera.backend is a
// one-line change; a backend ignores the keys that do not apply to it.
// camera.sim.* and camera.folder.* only matter for their backends but are
// always validated.
#include <cstdint>
#include <optional>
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
  double frame_rate_hz = 25;        // camera.frame_rate_hz (free-run; default camera.fps)
  std::string trigger = "free_run"; // camera.trigger: free_run | software | line
  std::string trigger_line = "Line0";  // camera.trigger_line (trigger: line)
  int buffer_count = 8;             // camera.buffer_count
  int packet_size = 0;              // camera.gige.packet_size: 0 = auto-negotiate
  int packet_timeout_ms = 20;       // camera.gige.packet_timeout_ms
  int frame_retention_ms = 200;     // camera.gige.frame_retention_ms
  int socket_buffer_bytes = 0;      // camera.gige.socket_buffer_bytes: 0 = auto
  bool packet_resend = true;        // camera.gige.packet_resend: ask the camera to resend lost GVSP packets
};

struct V4l2Config {
  std::string device = "/dev/video0";  // camera.device ("" = /dev/video0)
  int width = 0, height = 0;           // camera.roi width/height (0 = driver default; x, y must be 0)
  double frame_rate_hz = 25;           // camera.frame_rate_hz (default camera.fps)
  int buffer_count = 4;                // camera.buffer_count
  // camera.pixel_format: auto | GREY | YUYV | UYVY | NV12 | NV21 | YU12 | YV12 | BA81 | GBRG | GRBG | RGGB.
  // auto = the first the driver offers in that order (GREY first: no conversion).
  std::string pixel_format = "auto";
};

struct SimMotion {
  std::string kind = "static";      // camera.sim.motion.kind: static | linear | circular
  cv::Vec3d velocity_mm_s{0, 0, 0}; // camera.sim.motion.velocity_mm_s (linear)
  double radius_mm = 0;             // camera.sim.motion.radius_mm (circular, in the x-y plane)
  double period_s = 10;             // camera.sim.motion.period_s (circular)
  double travel_mm = 0;             // camera.sim.motion.travel_mm (linear: bounce within +-travel; 0 = unbounded)
};

struct SimConfig {
  // camera.sim.{image_size, look, background, foreground, lambert_ambient, blur_sigma_px,
  // noise_sigma, salt_pepper, seed, supersample, spheres[].center_mm, spheres[].radius_mm}.
  // A sphere radius of 0 means "camera.sim.radius_mm, else sphere.radius_mm"; the
  // daemon fills it in (resolve_sim_radius) before the source starts.
  sim::SceneSpec scene;
  SimMotion motion;                 // camera.sim.motion
  bool use_own_calibration = false; // true when camera.sim.calibration was given
  std::string truth_jsonl;          // camera.sim.truth_jsonl: ground truth per frame, JSON Lines ("" = off)
};

struct FolderConfig {
  std::string path;                 // camera.folder.path (required for backend folder)
  bool loop = true;                 // camera.folder.loop: start over after the last image
  std::optional<cv::Size> image_size;  // calibration.image_size: frames of another size are refused from the header
};

struct CameraConfig {
  std::string backend = "sim";      // camera.backend: aravis | v4l2 | sim | folder
  double fps = 25;                  // camera.fps (sim / folder pacing; default for camera.frame_rate_hz)
  int frame_timeout_ms = 2000;      // camera.frame_timeout_ms: no frame for this long = stalled
  int reopen_after_ms = 5000;       // camera.reopen_after_ms: stalled this long = reopen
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
CameraConfig parse_camera_config(ConfigSection& camera, const CameraModel& calibration,
                                 double sphere_radius_mm = 0);

// Gives every sim sphere without a radius `sphere_radius_mm` (sphere.radius_mm).
void resolve_sim_radius(CameraConfig& cfg, double sphere_radius_mm);

}  // namespace sphered
