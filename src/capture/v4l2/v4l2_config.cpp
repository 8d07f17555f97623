#include "capture/v4l2/v4l2_config.hpp"

#include "capture/aravis/aravis_config.hpp"  // kMinBufferCount, kMaxBufferCount
#include "capture/hardware_keys.hpp"

namespace sphered {

void parse_v4l2_config(ConfigSection& s, bool selected, double fps, V4l2Config& c) {
  const std::string device = s.string("device", "");
  if (!device.empty()) c.device = device;
  if (const auto r = read_roi(s)) {
    if (selected && ((*r)[0] != 0 || (*r)[1] != 0))
      s.fail("roi", ConfigSection::render(s.raw("roi")),
             "the v4l2 backend sets only the image size: x and y must be 0");
    c.width = (*r)[2];
    c.height = (*r)[3];
  }
  c.frame_rate_hz = s.number("frame_rate_hz", fps, 0.1, 1000);
  c.buffer_count = static_cast<int>(s.integer("buffer_count", c.buffer_count, kMinBufferCount, kMaxBufferCount));
  c.pixel_format =
      s.choice("pixel_format", c.pixel_format,
               {"auto", "GREY", "YUYV", "UYVY", "NV12", "NV21", "YU12", "YV12", "BA81", "GBRG", "GRBG", "RGGB"});
}

}  // namespace sphered
