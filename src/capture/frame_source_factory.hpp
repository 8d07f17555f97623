#pragma once
// Building the configured FrameSource: the capture layer's entry point for the
// application (start-up only; the factories throw StartupError).
#include <memory>

#include "capture/camera_config.hpp"
#include "sphered/capture/frame_source.hpp"

namespace sphered {

// Factories, one per backend folder. Those for backends not compiled in throw
// StartupError naming the CMake option.
std::unique_ptr<FrameSource> make_aravis_source(const CameraConfig& cfg);
std::unique_ptr<FrameSource> make_v4l2_source(const CameraConfig& cfg);
std::unique_ptr<FrameSource> make_sim_source(const CameraConfig& cfg);
std::unique_ptr<FrameSource> make_folder_source(const CameraConfig& cfg);
// Dispatches on cfg.backend.
std::unique_ptr<FrameSource> make_frame_source(const CameraConfig& cfg);

}  // namespace sphered
