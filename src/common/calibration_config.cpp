#include "sphered/calibration_config.hpp"

#include <cmath>
#include <string>

#include "sphered/config_section.hpp"

namespace sphered {

CameraModel parse_calibration(ConfigSection& s) {
  CameraModel cam;
  YAML::Node km = s.raw("camera_matrix");
  const std::string kkey = s.key_path("camera_matrix");
  const char* krule = "must be a 3x3 matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0";
  if (!km) throw ConfigError(kkey, "<missing>", std::string(krule) + " (required)");
  if (!km.IsSequence() || km.size() != 3) throw ConfigError(kkey, ConfigSection::render(km), krule);
  double k[3][3];
  for (int r = 0; r < 3; ++r) {
    if (!km[r].IsSequence() || km[r].size() != 3) throw ConfigError(kkey, ConfigSection::render(km), krule);
    for (int c = 0; c < 3; ++c) {
      if (!km[r][c].IsScalar() || !YAML::convert<double>::decode(km[r][c], k[r][c]) || !std::isfinite(k[r][c]))
        throw ConfigError(kkey, ConfigSection::render(km), krule);
    }
  }
  if (!(k[0][0] > 0) || !(k[1][1] > 0) || k[1][0] != 0 || k[2][0] != 0 || k[2][1] != 0 || k[2][2] != 1)
    throw ConfigError(kkey, ConfigSection::render(km), krule);
  if (k[0][1] != 0) throw ConfigError(kkey, ConfigSection::render(km), "skew (row 0, column 1) must be 0");
  cam.fx = k[0][0];
  cam.fy = k[1][1];
  cam.cx = k[0][2];
  cam.cy = k[1][2];
  if (s.has("dist_coeffs")) {
    auto d = s.numbers("dist_coeffs", 4, 5);
    for (std::size_t i = 0; i < d.size(); ++i) cam.dist[i] = d[i];
  } else {
    s.raw("dist_coeffs");
  }
  if (s.has("image_size")) {
    auto sz = s.numbers("image_size", 2, 2);
    if (sz[0] < 16 || sz[1] < 16 || sz[0] > 65535 || sz[1] > 65535 || sz[0] != std::floor(sz[0]) ||
        sz[1] != std::floor(sz[1]))
      s.fail("image_size", ConfigSection::render(s.raw("image_size")), "must be [width, height], integers in [16, 65535]");
    cam.image_size = cv::Size(static_cast<int>(sz[0]), static_cast<int>(sz[1]));
  } else {
    s.raw("image_size");
  }
  return cam;
}

}  // namespace sphered
