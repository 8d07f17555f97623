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

// Frames (--replay, camera.backend folder). Only PNG and PGM/PPM are decoded
// (io/image_decode.hpp); the other extensions are listed so that such a file
// gets an error line ("unsupported image format") instead of being skipped.
inline constexpr std::array<std::string_view, 9> kFrameImageExtensions = {".png",  ".pgm", ".pnm", ".ppm", ".tif",
                                                                          ".tiff", ".bmp", ".jpg", ".jpeg"};

bool has_image_extension(const std::filesystem::path& p, std::span<const std::string_view> extensions);

// nullopt (and *error, when given: "cannot read folder '<dir>': <reason>") when
// the folder cannot be listed. include_special: also list entries that are not
// regular files (FIFOs, devices, dangling links, symlink loops; never
// directories), so that a reader that refuses them without blocking
// (decode_image_file) reports each one instead of skipping it silently.
std::optional<std::vector<std::filesystem::path>> list_image_files(const std::filesystem::path& dir,
                                                                   std::span<const std::string_view> extensions,
                                                                   std::string* error = nullptr,
                                                                   bool include_special = false);

}  // namespace sphered
