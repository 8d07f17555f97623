#include "sphered/state/status.hpp"

namespace sphered {

const char* to_string(ErrorCode c) { return enum_name(kErrorCodeNames, c); }

}  // namespace sphered
