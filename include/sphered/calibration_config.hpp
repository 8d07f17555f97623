#pragma once
// The calibration keys (camera_matrix, dist_coeffs, image_size) of one YAML
// section. Shared by the daemon's configuration (calibration: or the file named
// by calibration_file:), camera.sim.calibration and sphered-calibrate's output.
// Start-up only: throws ConfigError naming key, value and rule.
#include "sphered/camera_model.hpp"

namespace sphered {

// The largest frame side any camera backend delivers (the largest GigE / USB3
// sensors are ~14k x 10k): calibration.image_size is held to it, and frame
// files without a calibrated size are refused above it from their header
// (io/image_decode.hpp); at 8 bit it bounds a frame to 256 MiB.
inline constexpr int kMaxFrameSide = 16384;
class ConfigSection;

CameraModel parse_calibration(ConfigSection& s);

}  // namespace sphered
