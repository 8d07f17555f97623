#include "capture/aravis/aravis_config.hpp"

#include "capture/hardware_keys.hpp"

namespace sphered {

void parse_aravis_config(ConfigSection& s, double fps, AravisConfig& c) {
  c.device = s.string("device", "");
  if (const auto r = read_roi(s)) {
    c.roi_x = (*r)[0];
    c.roi_y = (*r)[1];
    c.roi_width = (*r)[2];
    c.roi_height = (*r)[3];
  }
  c.exposure_us = s.number("exposure_us", c.exposure_us, 1, 10'000'000);
  c.gain_db = s.number("gain_db", c.gain_db, -20, 60);
  c.frame_rate_hz = s.number("frame_rate_hz", fps, 0.1, 1000);
  c.trigger = s.choice("trigger", c.trigger, kTriggerNames);
  c.trigger_line = s.string("trigger_line", c.trigger_line);
  if (c.trigger_line.empty()) s.fail("trigger_line", "''", "must name an input line, e.g. Line0");
  c.buffer_count = static_cast<int>(s.integer("buffer_count", c.buffer_count, kMinBufferCount, kMaxBufferCount));
  ConfigSection g = s.section("gige");
  c.packet_size = static_cast<int>(g.integer("packet_size", c.packet_size, 0, 16384));
  if (c.packet_size != 0 && c.packet_size < 576)
    g.fail("packet_size", std::to_string(c.packet_size), "must be 0 (auto) or in [576, 16384]");
  c.packet_timeout_ms = static_cast<int>(g.integer("packet_timeout_ms", c.packet_timeout_ms, 1, 10000));
  c.frame_retention_ms = static_cast<int>(g.integer("frame_retention_ms", c.frame_retention_ms, 1, 60000));
  c.socket_buffer_bytes =
      static_cast<int>(g.integer("socket_buffer_bytes", c.socket_buffer_bytes, 0, 1024 * 1024 * 1024));
  c.packet_resend = g.boolean("packet_resend", c.packet_resend);
  g.finish();
}

std::string aravis_config_error(const AravisConfig& c) {
  if (c.trigger == Trigger::line && c.trigger_line.empty())
    return "camera.trigger_line must name a line (e.g. Line0) when camera.trigger is line";
  if (c.buffer_count < kMinBufferCount || c.buffer_count > kMaxBufferCount)
    return "camera.buffer_count = " + std::to_string(c.buffer_count) + ": must be in [" +
           std::to_string(kMinBufferCount) + ", " + std::to_string(kMaxBufferCount) + "]";
  if (c.roi_x < 0 || c.roi_y < 0 || c.roi_width < 0 || c.roi_height < 0) return "camera.roi values must be >= 0";
  if (!(c.exposure_us > 0) || !(c.exposure_us < 1e300)) return "camera.exposure_us must be > 0 and finite";
  if (!(c.gain_db > -1e300 && c.gain_db < 1e300)) return "camera.gain_db must be finite";
  if (c.trigger == Trigger::free_run && !(c.frame_rate_hz > 0)) return "camera.frame_rate_hz must be > 0";
  if (c.packet_size < 0 || c.packet_timeout_ms < 0 || c.frame_retention_ms < 0 || c.socket_buffer_bytes < 0)
    return "camera.gige.* values must be >= 0";
  return {};
}

}  // namespace sphered
