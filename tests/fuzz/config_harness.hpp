#pragma once
// The config loader under arbitrary text: parse_config() must either return a
// Config or throw ConfigError with a bounded message; anything else (another
// exception, a crash, a hang, unbounded memory) is a finding. Shared by the
// libFuzzer target (fuzz_config.cpp) and the corpus replay in the normal
// suite (test_fuzz_corpus.cpp).
#include <cstddef>
#include <cstdint>
#include <string>

namespace sphered::fuzz {

// "" when the input was handled as the rules say, else what went wrong.
std::string run_config(const std::uint8_t* data, std::size_t size);

}  // namespace sphered::fuzz
