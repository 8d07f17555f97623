#pragma once
// Image files of a folder, as --replay, the folder backend and the calibration
// tool read them: regular files with one of the given extensions (any case),
// sorted by file name. Pure; thread-safe.
#include <array>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace sphered {

// Frames (--replay, camera.backend folder): the 8-bit grey formats OpenCV reads.
inline constexpr std::array<std::string_view, 8> kFrameImageExtensions = {".png", ".pgm", ".pnm", ".tif",
                                                                          ".tiff", ".bmp", ".jpg", ".jpeg"};

bool has_image_extension(const std::filesystem::path& p, std::span<const std::string_view> extensions);

// nullopt (and *error, when given: "cannot read folder '<dir>': <reason>") when
// the folder cannot be listed.
std::optional<std::vector<std::filesystem::path>> list_image_files(const std::filesystem::path& dir,
                                                                    std::span<const std::string_view> extensions,
                                                                    std::string* error = nullptr);

}  // namespace sphered
