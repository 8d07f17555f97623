#pragma once
// PNG (libpng) and JPEG (libjpeg-turbo) encoding of 8-bit grey or BGR images:
// the saved frames, `--annotate` and the status page's /frame.jpg. The daemon
// links these two small libraries instead of OpenCV's imgcodecs, which would
// bring GDAL, poppler, MariaDB, curl ... back into a network service (see
// io/image_decode.hpp for the reading side).
//
// Failures are values (false + error text), never exceptions. Pure
// functions; thread-safe (each call has its own codec state).
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace sphered {

// `img`: CV_8UC1 (grey) or CV_8UC3 (BGR, as OpenCV draws). compression 0-9
// (zlib level; 1 = fast, what the frame saver uses).
bool encode_png(const cv::Mat& img, std::vector<std::uint8_t>& out, int compression, std::string* error);
// quality 1-100.
bool encode_jpeg(const cv::Mat& img, std::vector<std::uint8_t>& out, int quality, std::string* error);
// encode_png() into `path` (written whole, then closed; false if any step fails).
bool write_png_file(const std::string& path, const cv::Mat& img, int compression, std::string* error);

}  // namespace sphered
