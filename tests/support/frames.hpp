#pragma once
// Shared by the measurement tests: a rendered or loaded image wrapped as the
// Frame the pipeline measures (status ok, the given sequence number).
#include <cstdint>

#include <opencv2/core.hpp>

#include "sphered/frame.hpp"

namespace sphered::test_support {

inline Frame frame_of(const cv::Mat& img, std::uint64_t seq = 0) {
  Frame f;
  f.image = img;
  f.meta.sequence = seq;
  return f;
}

}  // namespace sphered::test_support
