#include "sphered/capture/camera_config.hpp"

#include "sphered/config_reader.hpp"

namespace sphered {

CameraConfig parse_camera_config(ConfigSection& s, const CameraModel& calibration) {
  CameraConfig c;
  c.backend = s.choice("backend", c.backend, {"aravis", "v4l2", "sim", "folder"});
  c.fps = s.number("fps", c.fps, 0.1, 1000);
  c.frame_timeout_ms = static_cast<int>(s.integer("frame_timeout_ms", c.frame_timeout_ms, 10, 600000));
  c.reopen_after_ms = static_cast<int>(s.integer("reopen_after_ms", c.reopen_after_ms, 10, 3600000));
  c.reconnect_backoff_max_ms =
      static_cast<int>(s.integer("reconnect_backoff_max_ms", c.reconnect_backoff_max_ms, 100, 3600000));
  c.sim.scene.camera = calibration;
  s.finish();
  return c;
}

}  // namespace sphered
