#pragma once
// How an ArvBufferStatus is reported: the counter key in SourceStats::errors
// and the FrameStatus the frame is delivered with. Pure; no Aravis calls, so
// the mapping is unit-tested without a camera.
#include <string_view>

#include "sphered/frame.hpp"

namespace sphered::aravis {

struct BufferStatusInfo {
  std::string_view name;  // stable counter key, e.g. "missing_packets"
  FrameStatus status;     // ok only for success
};

// `raw` is the integer value of ArvBufferStatus (UNKNOWN = -1, SUCCESS = 0, ...).
// Values this Aravis version does not define map to {"unknown", corrupt}, so
// nothing is silently treated as a good frame.
BufferStatusInfo describe_buffer_status(int raw);

}  // namespace sphered::aravis
