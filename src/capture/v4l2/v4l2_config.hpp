#pragma once
// camera.* keys of the V4L2 backend (src/capture/v4l2/). Each field's
// comment names its config key.
#include <string>

namespace sphered {
class ConfigSection;

struct V4l2Config {
  std::string device = "/dev/video0";  // camera.device ("" = /dev/video0)
  int width = 0, height = 0;           // camera.roi width/height (0 = driver default; x, y must be 0)
  double frame_rate_hz = 25;           // camera.frame_rate_hz (default camera.fps)
  int buffer_count = 4;                // camera.buffer_count
  // camera.pixel_format: auto | GREY | YUYV | UYVY | NV12 | NV21 | YU12 | YV12 | BA81 | GBRG | GRBG | RGGB.
  // auto = the first the driver offers in that order (GREY first: no conversion).
  std::string pixel_format = "auto";
};

// Reads the V4L2 keys of the camera: section (always validated). `selected`:
// camera.backend is v4l2 (only then must camera.roi's x and y be 0).
void parse_v4l2_config(ConfigSection& camera, bool selected, double fps, V4l2Config& out);

}  // namespace sphered
