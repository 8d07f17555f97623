// libFuzzer target: arbitrary byte streams into the Modbus framing, PDU
// handling and PLC state machine. Any violated invariant aborts.
#include <cstdio>
#include <cstdlib>

#include "modbus_frame_harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string e = sphered::fuzz::run_modbus_frames(data, size);
  if (!e.empty()) {
    std::fprintf(stderr, "invariant violated: %s\n", e.c_str());
    std::abort();
  }
  return 0;
}
