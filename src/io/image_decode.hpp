#pragma once
// Frame files as the daemon reads them (--replay, camera.backend folder):
// PNG (libpng) and PGM/PPM (P2, P3, P5, P6, hand-parsed), decoded to 8-bit
// grey. The size in the file header is checked against the limits BEFORE any
// pixel is decoded, so a 74-byte PNG claiming 65535 x 65535 or a PNG bomb
// costs nothing; memory is bounded by the limits (one 8-bit frame plus one
// row). Every failure is a value (error text), never an exception: this is on
// the per-frame path (error policy in include/sphered/error.hpp).
//
// This module replaces OpenCV's imgcodecs in the daemon: imgcodecs pulls
// GDAL, poppler, MariaDB, curl, X11 ... into a network service, and its size
// limit (CV_IO_MAX_IMAGE_PIXELS) is an exception after the header was read.
// The tools (sphered-calibrate) keep imgcodecs for their wider format list.
//
// Pure functions; thread-safe.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>

#include <opencv2/core.hpp>

#include "sphered/calibration_config.hpp"

namespace sphered {

// kMaxFrameSide (sphered/calibration_config.hpp): the largest frame decoded when
// calibration.image_size is not set.

struct ImageLimits {
  int max_width = kMaxFrameSide;
  int max_height = kMaxFrameSide;
  std::optional<cv::Size> exact;  // calibration.image_size: any other size is refused from the header
};

struct DecodedImage {
  cv::Mat image;      // CV_8UC1 when ok
  std::string error;  // why not, for the frame's error line
  bool ok() const { return error.empty() && !image.empty(); }
};

// Opens `path` (never blocking: a FIFO or device is refused as "not a regular
// file" without being read), detects the format from its first bytes and
// decodes it.
DecodedImage decode_image_file(const std::filesystem::path& path, const ImageLimits& limits);

// The same from memory (tests, fuzzing).
DecodedImage decode_image_buffer(std::span<const std::uint8_t> bytes, const ImageLimits& limits);

}  // namespace sphered
