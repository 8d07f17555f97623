#pragma once
// camera.* keys of the folder (image files) backend (src/capture/folder/). Each field's
// comment names its config key.
#include <optional>
#include <string>

#include <opencv2/core.hpp>

namespace sphered {
class ConfigSection;

struct FolderConfig {
  std::string path;                    // camera.folder.path (required for backend folder)
  bool loop = true;                    // camera.folder.loop: start over after the last image
  std::optional<cv::Size> image_size;  // calibration.image_size (not a key here): other sizes refused from the header
};

// Reads camera.folder; `selected`: camera.backend is folder (then path is required).
void parse_folder_config(ConfigSection& folder, bool selected, FolderConfig& out);

}  // namespace sphered
