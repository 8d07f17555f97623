#include "sphered/measurement.hpp"

namespace sphered {

const char* to_string(MeasureStatus s) {
  switch (s) {
    case MeasureStatus::ok: return "ok";
    case MeasureStatus::no_sphere: return "no_sphere";
    case MeasureStatus::error: return "error";
  }
  return "?";
}

}  // namespace sphered
