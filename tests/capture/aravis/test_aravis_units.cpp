// Pure parts of the Aravis backend: frame id unwrapping and buffer status mapping.
#include <arv.h>
#include <gtest/gtest.h>

#include <vector>

#include "buffer_status.hpp"
#include "frame_id.hpp"

using sphered::FrameStatus;
using sphered::aravis::describe_buffer_status;
using sphered::aravis::FrameIdUnwrapper;

namespace {
std::vector<std::uint64_t> unwrap_all(FrameIdUnwrapper& u, const std::vector<std::uint64_t>& raw) {
  std::vector<std::uint64_t> out;
  for (auto r : raw) out.push_back(u.unwrap(r));
  return out;
}
}  // namespace

TEST(FrameIdUnwrapper, GvspSixteenBitWrapSkipsZero) {
  // GVSP block ids run 1..65535 and never use 0 (what Aravis' fake camera and
  // GigE cameras send).
  FrameIdUnwrapper u;
  const auto ids = unwrap_all(u, {65533, 65534, 65535, 1, 2, 3});
  EXPECT_EQ(ids, (std::vector<std::uint64_t>{65533, 65534, 65535, 65536, 65537, 65538}));
  EXPECT_EQ(u.mode(), FrameIdUnwrapper::Mode::gvsp16);
}

TEST(FrameIdUnwrapper, ManyWrapsStayStrictlyIncreasing) {
  FrameIdUnwrapper u;
  std::uint64_t raw = 60000, prev = 0;
  for (int i = 0; i < 300000; ++i) {
    const std::uint64_t id = u.unwrap(raw);
    if (i > 0) {
      ASSERT_EQ(id, prev + 1) << "at step " << i << " raw " << raw;
    }
    prev = id;
    raw = raw == 65535 ? 1 : raw + 1;
  }
  EXPECT_EQ(prev, 60000u + 300000u - 1);
}

TEST(FrameIdUnwrapper, DroppedFramesAcrossTheWrapShowAsAGap) {
  FrameIdUnwrapper u;
  EXPECT_EQ(u.unwrap(65530), 65530u);
  EXPECT_EQ(u.unwrap(4), 65530u + 9);  // 65531..65535 and 1..3 lost: 8 frames missing
}

TEST(FrameIdUnwrapper, PlainSixteenBitCounterThatUsesZero) {
  FrameIdUnwrapper u;
  const auto ids = unwrap_all(u, {65534, 65535, 0, 1});
  EXPECT_EQ(ids, (std::vector<std::uint64_t>{65534, 65535, 65536, 65537}));
  EXPECT_EQ(u.mode(), FrameIdUnwrapper::Mode::plain16);
  // After the switch the period is 65536.
  std::uint64_t last = 65537;
  for (std::uint64_t r = 2; r <= 65535; ++r) last = u.unwrap(r);
  EXPECT_EQ(u.unwrap(0), last + 1);
}

TEST(FrameIdUnwrapper, SixtyFourBitIdsPassThrough) {
  FrameIdUnwrapper u;
  const auto ids = unwrap_all(u, {100, 0x1'0000'0005ull, 0x1'0000'0006ull});
  EXPECT_EQ(u.mode(), FrameIdUnwrapper::Mode::wide64);
  EXPECT_EQ(ids[2] - ids[1], 1u);
  EXPECT_LT(ids[0], ids[1]);
}

TEST(FrameIdUnwrapper, LateAndDuplicateFramesDoNotMoveTheCounter) {
  FrameIdUnwrapper u;
  EXPECT_EQ(u.unwrap(10), 10u);
  EXPECT_EQ(u.unwrap(12), 12u);
  EXPECT_EQ(u.unwrap(11), 11u);  // late
  EXPECT_EQ(u.unwrap(12), 12u);  // duplicate
  EXPECT_EQ(u.unwrap(13), 13u);
  // Late across the wrap.
  FrameIdUnwrapper w;
  w.unwrap(65535);
  EXPECT_EQ(w.unwrap(1), 65536u);
  EXPECT_EQ(w.unwrap(65535), 65535u);
  EXPECT_EQ(w.unwrap(2), 65537u);
}

TEST(FrameIdUnwrapper, CounterResetContinuesAfterTheLastId) {
  FrameIdUnwrapper u;
  u.unwrap(30000);
  u.unwrap(30001);
  // A camera restart: the counter starts over far behind.
  EXPECT_EQ(u.unwrap(1), 30002u);
  EXPECT_EQ(u.unwrap(2), 30003u);
}

TEST(FrameIdUnwrapper, RebaseAfterReconnect) {
  FrameIdUnwrapper u;
  u.unwrap(500);
  u.unwrap(501);
  u.rebase();
  // Whatever the camera's counter says now (here: ahead), ids continue by one.
  EXPECT_EQ(u.unwrap(20000), 502u);
  EXPECT_EQ(u.unwrap(20001), 503u);
  // Rebase before the first id is a no-op.
  FrameIdUnwrapper v;
  v.rebase();
  EXPECT_EQ(v.unwrap(7), 7u);
  EXPECT_EQ(v.unwrap(8), 8u);
}

TEST(BufferStatus, EveryAravisStatusHasAKindAndOnlySuccessIsOk) {
  EXPECT_EQ(describe_buffer_status(ARV_BUFFER_STATUS_SUCCESS).status, FrameStatus::ok);
  struct Case {
    int raw;
    const char* name;
    FrameStatus status;
  };
  const Case cases[] = {
      {ARV_BUFFER_STATUS_CLEARED, "cleared", FrameStatus::incomplete},
      {ARV_BUFFER_STATUS_TIMEOUT, "timeout", FrameStatus::incomplete},
      {ARV_BUFFER_STATUS_MISSING_PACKETS, "missing_packets", FrameStatus::incomplete},
      {ARV_BUFFER_STATUS_FILLING, "filling", FrameStatus::incomplete},
      {ARV_BUFFER_STATUS_ABORTED, "aborted", FrameStatus::incomplete},
      {ARV_BUFFER_STATUS_WRONG_PACKET_ID, "wrong_packet_id", FrameStatus::corrupt},
      {ARV_BUFFER_STATUS_SIZE_MISMATCH, "size_mismatch", FrameStatus::corrupt},
      {ARV_BUFFER_STATUS_UNKNOWN, "unknown", FrameStatus::corrupt},
      {4242, "unknown", FrameStatus::corrupt},  // a status a newer Aravis might add
  };
  for (const auto& c : cases) {
    const auto info = describe_buffer_status(c.raw);
    EXPECT_EQ(info.name, c.name) << c.raw;
    EXPECT_EQ(info.status, c.status) << c.raw;
  }
}
