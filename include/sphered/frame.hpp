#pragma once
// A frame and its metadata, as every capture backend delivers it.
#include <cstdint>
#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "sphered/enum_names.hpp"

namespace sphered {

enum class FrameStatus : std::uint8_t {
  ok,          // complete frame
  incomplete,  // missing packets / truncated transfer: counted, not measured
  corrupt,     // unreadable or wrong size / format: counted, not measured
};
inline constexpr EnumTable<FrameStatus, 3> kFrameStatusNames{
    {{FrameStatus::ok, "ok"}, {FrameStatus::incomplete, "incomplete"}, {FrameStatus::corrupt, "corrupt"}}};
const char* to_string(FrameStatus s);

struct FrameMetadata {
  std::uint64_t sequence = 0;         // sphered's own counter, per source, starts at 0, never wraps
  std::uint64_t source_frame_id = 0;  // the camera's frame id, unwrapped to 64 bit
  std::int64_t t_realtime_ns = 0;     // CLOCK_REALTIME at capture (camera timestamp when available)
  std::int64_t t_monotonic_ns = 0;    // CLOCK_MONOTONIC when the frame reached sphered
  FrameStatus status = FrameStatus::ok;
  std::string name;   // file name for folder/replay sources, else empty
  std::string error;  // why status != ok
};

// 8-bit mono image plus metadata. `image` may wrap a backend buffer: `keepalive`
// owns it and hands it back to the backend when the last copy of the Frame dies
// (so a buffer is requeued only after the pipeline is done with it).
struct Frame {
  cv::Mat image;  // CV_8UC1
  FrameMetadata meta;
  std::shared_ptr<void> keepalive;
};

std::int64_t now_realtime_ns();
std::int64_t now_monotonic_ns();

}  // namespace sphered
