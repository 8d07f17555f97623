#pragma once
// camera.* keys of the Aravis (GigE Vision / USB3 Vision) backend (src/capture/aravis/). Each field's
// comment names its config key.
// The hardware keys (device, roi, exposure_us, ...) sit directly under camera: and
// are shared with the v4l2 backend, so switching camera.backend is a one-line change.
#include <string>

#include "sphered/enum_names.hpp"

namespace sphered {
// Limits every backend and the parser share (one definition of each range).
inline constexpr int kMinBufferCount = 2, kMaxBufferCount = 64;

enum class Trigger { free_run, software, line };
inline constexpr EnumTable<Trigger, 3> kTriggerNames{
    {{Trigger::free_run, "free_run"}, {Trigger::software, "software"}, {Trigger::line, "line"}}};
}  // namespace sphered

namespace sphered {
class ConfigSection;

struct AravisConfig {
  std::string device;        // camera.device: device id, serial or IP ("" = first found)
  int roi_x = 0, roi_y = 0;  // camera.roi: [x, y, width, height]; width/height 0 = full sensor
  int roi_width = 0, roi_height = 0;
  double exposure_us = 10000;           // camera.exposure_us
  double gain_db = 0;                   // camera.gain_db
  double frame_rate_hz = 25;            // camera.frame_rate_hz (free-run; default camera.fps)
  Trigger trigger = Trigger::free_run;  // camera.trigger: free_run | software | line
  std::string trigger_line = "Line0";   // camera.trigger_line (trigger: line)
  int buffer_count = 8;                 // camera.buffer_count
  int packet_size = 0;                  // camera.gige.packet_size: 0 = auto-negotiate
  int packet_timeout_ms = 20;           // camera.gige.packet_timeout_ms
  int frame_retention_ms = 200;         // camera.gige.frame_retention_ms
  int socket_buffer_bytes = 0;          // camera.gige.socket_buffer_bytes: 0 = auto
  bool packet_resend = true;            // camera.gige.packet_resend: ask the camera to resend lost GVSP packets
};

// Reads the Aravis keys of the camera: section (it is always validated, whatever
// camera.backend says). `fps` is camera.fps, the default of camera.frame_rate_hz.
void parse_aravis_config(ConfigSection& camera, double fps, AravisConfig& out);
// The rule a setting breaks, or "" (one check for the parser and for a
// programmatic AravisConfig at start-up).
std::string aravis_config_error(const AravisConfig& c);

}  // namespace sphered
