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

TEST(FuzzCorpus, ModbusFramesReplayCleanly) {
  const std::filesystem::path dir = std::filesystem::path(SPHERED_SOURCE_DIR) / "tests/fuzz/corpus/modbus_frames";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::ifstream f(e.path(), std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_EQ(sphered::fuzz::run_modbus_frames(bytes.data(), bytes.size()), "") << e.path();
    ++n;
  }
  EXPECT_GE(n, 20u) << "the corpus lost its seeds";
}

// The config loader's corpus (tests/fuzz/corpus/config: the hostile configs of
// tests/data/hostile, the shipped configs and what fuzz_config found).
TEST(FuzzCorpus, ConfigLoaderReplaysCleanly) {
  const std::filesystem::path dir = std::filesystem::path(SPHERED_SOURCE_DIR) / "tests/fuzz/corpus/config";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  std::size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::ifstream f(e.path(), std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_EQ(sphered::fuzz::run_config(bytes.data(), bytes.size()), "") << e.path();
    ++n;
  }
  EXPECT_GE(n, 15u) << "the corpus lost its seeds";
}

}  // namespace
