#include "sphered/state/status.hpp"

namespace sphered {

const char* to_string(ErrorCode c) {
  switch (c) {
    case ErrorCode::none: return "none";
    case ErrorCode::no_sphere: return "no_sphere";
    case ErrorCode::fewer_spheres: return "fewer_spheres";
    case ErrorCode::camera_lost: return "camera_lost";
    case ErrorCode::frame_timeout: return "frame_timeout";
    case ErrorCode::fit_rejected: return "fit_rejected";
    case ErrorCode::frame_corrupt: return "frame_corrupt";
    case ErrorCode::plc_watchdog: return "plc_watchdog";
    case ErrorCode::internal: return "internal";
  }
  return "?";
}

}  // namespace sphered
