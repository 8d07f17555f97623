#include "capture/hardware_keys.hpp"

#include <cmath>

namespace sphered {

std::optional<std::array<int, 4>> read_roi(ConfigSection& s) {
  if (!s.has("roi")) {
    s.raw("roi");
    return std::nullopt;
  }
  const auto r = s.numbers("roi", 4, 4);
  for (double v : r) {
    if (v < 0 || v > 65535 || v != std::floor(v))
      s.fail("roi", ConfigSection::render(s.raw("roi")), "must be [x, y, width, height], integers in [0, 65535]");
  }
  return std::array<int, 4>{static_cast<int>(r[0]), static_cast<int>(r[1]), static_cast<int>(r[2]),
                            static_cast<int>(r[3])};
}

cv::Vec3d read_vec3(ConfigSection& s, const std::string& key, const cv::Vec3d& def) {
  if (!s.has(key)) {
    s.raw(key);
    return def;
  }
  const auto v = s.numbers(key, 3, 3);
  return {v[0], v[1], v[2]};
}

}  // namespace sphered
