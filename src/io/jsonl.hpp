#pragma once
// The replay / live JSON Lines schema (a contract, see README "Output format").
#include <string>

#include "sphered/measurement.hpp"

namespace sphered {

// One JSON object, no trailing newline. `seq` is the frame's position.
std::string to_json_line(const Measurement& m);

}  // namespace sphered
