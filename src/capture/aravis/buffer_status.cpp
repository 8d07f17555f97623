#include "buffer_status.hpp"

#include <arv.h>

namespace sphered::aravis {

BufferStatusInfo describe_buffer_status(int raw) {
  // A frame with packets missing is a frame the camera did take: it is
  // "incomplete" (a network problem). The others mean the data cannot be
  // trusted to belong to one exposure at all: "corrupt".
  switch (static_cast<ArvBufferStatus>(raw)) {
    case ARV_BUFFER_STATUS_SUCCESS: return {"success", FrameStatus::ok};
    case ARV_BUFFER_STATUS_CLEARED: return {"cleared", FrameStatus::incomplete};
    case ARV_BUFFER_STATUS_TIMEOUT: return {"timeout", FrameStatus::incomplete};
    case ARV_BUFFER_STATUS_MISSING_PACKETS: return {"missing_packets", FrameStatus::incomplete};
    case ARV_BUFFER_STATUS_FILLING: return {"filling", FrameStatus::incomplete};
    case ARV_BUFFER_STATUS_ABORTED: return {"aborted", FrameStatus::incomplete};
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID: return {"wrong_packet_id", FrameStatus::corrupt};
    case ARV_BUFFER_STATUS_SIZE_MISMATCH: return {"size_mismatch", FrameStatus::corrupt};
    case ARV_BUFFER_STATUS_UNKNOWN: return {"unknown", FrameStatus::corrupt};
  }
  return {"unknown", FrameStatus::corrupt};
}

}  // namespace sphered::aravis
