#include "sphered/measurement.hpp"

namespace sphered {

const char* to_string(MeasureStatus s) { return enum_name(kMeasureStatusNames, s); }

}  // namespace sphered
