// Runs against a real V4L2 capture device when SPHERED_TEST_V4L2_DEVICE names
// one (e.g. /dev/video0, or a v4l2loopback device); skipped otherwise.
#include <gtest/gtest.h>

#include <cstdlib>

#include "sphered/capture/frame_source.hpp"
#include "capture/frame_source_factory.hpp"

using namespace sphered;

TEST(V4l2Device, StreamsFramesFromARealDevice) {
  const char* dev = std::getenv("SPHERED_TEST_V4L2_DEVICE");
  if (!dev || !*dev) GTEST_SKIP() << "set SPHERED_TEST_V4L2_DEVICE=/dev/videoN to run against a real device";
  CameraConfig c;
  c.backend = Backend::v4l2;
  c.v4l2.device = dev;
  auto src = make_frame_source(c);
  src->start();
  int ok = 0;
  std::uint64_t last_seq = 0;
  for (int i = 0; i < 50 && ok < 5; ++i) {
    auto f = src->next(std::chrono::milliseconds(2000));
    if (!f) continue;
    if (ok) {
      EXPECT_GT(f->meta.sequence, last_seq);
    }
    last_seq = f->meta.sequence;
    if (f->meta.status != FrameStatus::ok) continue;
    ASSERT_EQ(f->image.type(), CV_8UC1);
    EXPECT_GT(f->image.cols, 0);
    EXPECT_GT(f->image.rows, 0);
    EXPECT_GT(f->meta.t_realtime_ns, 0);
    ++ok;
  }
  EXPECT_EQ(ok, 5) << src->stats().last_error;
  src->stop();
  EXPECT_FALSE(src->stats().connected);
}
