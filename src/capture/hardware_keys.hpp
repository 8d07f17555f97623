#pragma once
// Readers for the camera: keys that several backends share (start-up only;
// they throw ConfigError through ConfigSection).
#include <array>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "sphered/config_section.hpp"

namespace sphered {

// camera.roi: [x, y, width, height], integers in [0, 65535]; nullopt when absent.
std::optional<std::array<int, 4>> read_roi(ConfigSection& camera);
// A [x, y, z] key, `def` when absent.
cv::Vec3d read_vec3(ConfigSection& s, const std::string& key, const cv::Vec3d& def);

}  // namespace sphered
