#include "capture/camera_config.hpp"

#include "sphered/config_section.hpp"

namespace sphered {

CameraConfig parse_camera_config(ConfigSection& s, const CameraModel& calibration, double sphere_radius_mm) {
  CameraConfig c;
  c.backend = s.choice("backend", c.backend, kBackendNames);
  c.fps = s.number("fps", c.fps, 0.1, 1000);
  c.frame_timeout_ms = static_cast<int>(s.integer("frame_timeout_ms", c.frame_timeout_ms, 10, 600000));
  c.reopen_after_ms = static_cast<int>(s.integer("reopen_after_ms", c.reopen_after_ms, 10, 3600000));
  c.reconnect_backoff_max_ms =
      static_cast<int>(s.integer("reconnect_backoff_max_ms", c.reconnect_backoff_max_ms, 100, 3600000));
  // Every backend's keys are validated, whichever is chosen: switching
  // camera.backend never turns a config that passed --check-config into an error.
  parse_aravis_config(s, c.fps, c.aravis);
  parse_v4l2_config(s, c.backend == Backend::v4l2, c.fps, c.v4l2);
  {
    ConfigSection ss = s.section("sim");
    parse_sim_config(ss, calibration, sphere_radius_mm, c.sim);
  }
  // calibration.image_size is held to 16384 a side (the largest frame a camera
  // backend delivers) by parse_calibration(); the simulator, which renders what
  // the calibration says in memory, has a lower limit.
  if (c.backend == Backend::sim) {
    const cv::Size sz = c.sim.scene.size;
    if (sz.width > 8192 || sz.height > 8192)
      throw ConfigError(c.sim.use_own_calibration ? "camera.sim.calibration.image_size" : "calibration.image_size",
                        "'" + std::to_string(sz.width) + "x" + std::to_string(sz.height) + "'",
                        "must be at most 8192 px a side with camera.backend sim (the simulator renders every frame "
                        "in memory)");
  }
  {
    ConfigSection f = s.section("folder");
    parse_folder_config(f, c.backend == Backend::folder, c.folder);
    c.folder.image_size = calibration.image_size;  // checked from each file's header
  }
  s.finish();
  return c;
}

void resolve_sim_radius(CameraConfig& cfg, double sphere_radius_mm) {
  for (auto& sp : cfg.sim.scene.spheres)
    if (sp.radius_mm <= 0) sp.radius_mm = sphere_radius_mm;
}

}  // namespace sphered
