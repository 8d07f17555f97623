// The register map table is data: its rows tile the block without gaps or
// overlaps, the constants agree with it, and docs/modbus.md carries exactly
// the generated tables.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "modbus/register_map.hpp"
#include "sphered/state/status.hpp"

using namespace sphered;
using namespace sphered::modbus;

namespace {

TEST(RegisterMap, InputTableTilesTheBlock) {
  std::uint16_t next = 0;
  for (const auto& e : input_register_table()) {
    EXPECT_EQ(e.first, next) << e.content;
    const int words = e.type == RegType::u32 ? 2 : e.type == RegType::u64 ? 4 : e.type == RegType::f32 ? 2 : 1;
    EXPECT_EQ(e.count % words, 0) << e.content;
    next = static_cast<std::uint16_t>(e.first + e.count);
  }
  EXPECT_EQ(next, kInputCount);
  EXPECT_LE(kBlockSize, 125) << "one FC04 read must cover the v1 block";
  EXPECT_EQ(ir::seq_end + 2, kBlockSize) << "v1 registers never move";
  // The appended uncertainty block: one read, bracketed by its own seq copies.
  EXPECT_EQ(ir::sigma_seq_begin, kBlockSize);
  EXPECT_EQ(ir::sigma_seq_begin + 2, ir::sphere_sigma);
  EXPECT_EQ(ir::sphere_sigma + 2 * kMaxSpheres, ir::sigma_seq_end);
  EXPECT_EQ(ir::sigma_seq_end + 2, kTargetBase);
  EXPECT_LE(kTargetBase - kBlockSize, 125) << "the uncertainty block is one read";
  EXPECT_LE(ir::sigma_seq_end + 2 - kBlockSize, 125);
  // The appended base-frame block (issue #12): the same rules.
  EXPECT_EQ(ir::base_seq_begin, kTargetBase + kMaxTargets * kTargetStride);
  EXPECT_EQ(ir::base_seq_begin + 2, ir::base_flags);
  EXPECT_EQ(ir::base_flags + 2, ir::base_spheres);
  EXPECT_EQ(ir::base_spheres + kMaxSpheres * ir::kBaseStride, ir::base_seq_end);
  EXPECT_EQ(ir::base_seq_end + 2, kBaseTargetBase);
  EXPECT_LE(kBaseTargetBase - ir::base_seq_begin, 125);
  // The base-frame target blocks (issue #12) end the map.
  EXPECT_EQ(kBaseTargetBase + kMaxTargets * kBaseTargetStride, kInputCount);
  EXPECT_EQ(ir::spheres + kMaxSpheres * ir::kSphereStride, ir::distances);
  EXPECT_EQ(ir::distances + 2 * kMaxDistances, ir::trigger_tag);
}

TEST(RegisterMap, BitsAndErrorCodesAreCompleteAndStable) {
  int b = 0;
  for (const auto& e : status_bit_table()) EXPECT_EQ(e.bit, b++);
  EXPECT_EQ(b, status_bit::scale_alarm + 1);
  EXPECT_LT(b, 16);
  // v1 bits keep their numbers; later ones are appended.
  EXPECT_EQ(status_bit::offline, 11);
  EXPECT_EQ(status_bit::result_stale, 12);
  EXPECT_EQ(status_bit::output_failing, 13);
  EXPECT_EQ(status_bit::scale_alarm, 14);
  b = 0;
  for (const auto& e : control_bit_table()) EXPECT_EQ(e.bit, b++);
  EXPECT_EQ((1 << b) - 1, control_bit::kDefinedMask);
  std::uint16_t c = 0;
  for (const auto& e : error_code_table()) {
    EXPECT_EQ(e.code, c);
    EXPECT_STREQ(e.name, to_string(static_cast<ErrorCode>(c)));
    ++c;
  }
  EXPECT_EQ(c, static_cast<std::uint16_t>(ErrorCode::internal) + 1);
}

TEST(RegisterMap, DocumentationCarriesTheGeneratedTables) {
  const std::string path = std::string(SPHERED_SOURCE_DIR) + "/docs/modbus.md";
  std::ifstream f(path);
  ASSERT_TRUE(f) << path;
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string md = register_map_markdown();
  EXPECT_NE(ss.str().find(md), std::string::npos)
      << path << " does not contain the generated register map; paste this:\n"
      << md;
  EXPECT_NE(md.find("| 120–121 | 30121–30122 | u32 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 1000–1563 | 41001–41564 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 404–563 | 30405–30564 | u16 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 338–401 | 30339–30402 | float32 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 124–139 | 30125–30140 | float32 |"), std::string::npos) << md;
}

TEST(RegisterMap, TargetBlockTilesItsStrideAndFitsOneRead) {
  std::uint16_t next = 0;
  for (const auto& e : target_block_table()) {
    EXPECT_EQ(e.first, next) << e.content;
    const int words = e.type == RegType::u32 || e.type == RegType::f32 ? 2 : 1;
    EXPECT_EQ(e.count % words, 0) << e.content;
    next = static_cast<std::uint16_t>(e.first + e.count);
  }
  EXPECT_EQ(next, kTargetStride);
  EXPECT_LE(kTargetStride, 125);
  EXPECT_EQ(ir::target::seq_end + 2, kTargetStride);
  EXPECT_EQ(kTargetBase + kMaxTargets * kTargetStride, ir::base_seq_begin);
  EXPECT_LE(kMirrorBase + kInputCount, 65536);
  int b = 0;
  for (const auto& e : target_bit_table()) EXPECT_EQ(e.bit, b++);
}

TEST(RegisterMap, BaseTargetBlockTilesItsStrideAndFitsOneRead) {
  std::uint16_t next = 0;
  for (const auto& e : base_target_block_table()) {
    EXPECT_EQ(e.first, next) << e.content;
    const int words = e.type == RegType::u32 || e.type == RegType::f32 ? 2 : 1;
    EXPECT_EQ(e.count % words, 0) << e.content;
    next = static_cast<std::uint16_t>(e.first + e.count);
  }
  EXPECT_EQ(next, kBaseTargetStride);
  EXPECT_LE(kBaseTargetStride, 125);
  EXPECT_EQ(ir::base_target::seq_end + 2, kBaseTargetStride);
  // Position, quaternion and Euler angles keep the camera-frame block's spacing (shifted by 2).
  EXPECT_EQ(ir::target::quaternion - ir::target::position, ir::base_target::quaternion - ir::base_target::position);
  EXPECT_EQ(ir::target::euler_zyx - ir::target::position, ir::base_target::euler_zyx - ir::base_target::position);
  int b = 0;
  for (const auto& e : base_target_bit_table()) EXPECT_EQ(e.bit, b++);
  // A valid base-frame pose needs a valid camera-frame one: the same bit number.
  EXPECT_EQ(base_target_bit::valid, target_bit::valid);
}

// The map is written once: the README links to docs/modbus.md instead of
// carrying a second copy that nothing would keep in step.
TEST(RegisterMap, ReadmeDoesNotCopyTheTables) {
  std::ifstream f(std::string(SPHERED_SOURCE_DIR) + "/README.md");
  ASSERT_TRUE(f);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(ss.str().find("| 120–121 | 30121–30122 | u32 |"), std::string::npos);
  EXPECT_NE(ss.str().find("docs/modbus.md"), std::string::npos);
}

}  // namespace
