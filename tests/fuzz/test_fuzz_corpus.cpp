// Replays the Modbus fuzz regression corpus through the same harness as the
// libFuzzer target, so every build (g++ included) re-checks past findings and
// the hostile seed frames.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "config_harness.hpp"
#include "modbus_frame_harness.hpp"

namespace {

// Every file of one corpus folder through a harness (it returns "" when the
// input was handled cleanly); at least `min_files` seeds must be there.
template <typename Harness>
void replay_corpus(const char* folder, std::size_t min_files, Harness run) {
  const std::filesystem::path dir = std::filesystem::path(SPHERED_SOURCE_DIR) / "tests/fuzz/corpus" / folder;
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::ifstream f(e.path(), std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_EQ(run(bytes.data(), bytes.size()), "") << e.path();
    ++n;
  }
  EXPECT_GE(n, min_files) << "the corpus lost its seeds";
}

TEST(FuzzCorpus, ModbusFramesReplayCleanly) { replay_corpus("modbus_frames", 20, sphered::fuzz::run_modbus_frames); }

// The config loader's corpus (tests/fuzz/corpus/config: the hostile configs of
// tests/data/hostile, the shipped configs and what fuzz_config found).
TEST(FuzzCorpus, ConfigLoaderReplaysCleanly) { replay_corpus("config", 15, sphered::fuzz::run_config); }

}  // namespace
