// libFuzzer target: arbitrary text into parse_config(), the loader behind
// --config and calibration_file. Any input that is not a Config or a bounded
// ConfigError aborts.
#include <cstdio>
#include <cstdlib>

#include "config_harness.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string e = sphered::fuzz::run_config(data, size);
  if (!e.empty()) {
    std::fprintf(stderr, "config loader: %s\n", e.c_str());
    std::abort();
  }
  return 0;
}
