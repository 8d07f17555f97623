#pragma once
// The calibration keys (camera_matrix, dist_coeffs, image_size) of one YAML
// section. Shared by the daemon's configuration (calibration: or the file named
// by calibration_file:), camera.sim.calibration and sphered-calibrate's output.
// Start-up only: throws ConfigError naming key, value and rule.
#include "sphered/camera_model.hpp"

namespace sphered {
class ConfigSection;

CameraModel parse_calibration(ConfigSection& s);

}  // namespace sphered
