// The V4L2 streaming loop against the scripted driver in fake_v4l2.hpp.
#include <gtest/gtest.h>

#include "capture/v4l2/v4l2_source.hpp"
#include "fake_v4l2.hpp"
#include "sphered/error.hpp"

using namespace sphered;
using sphered::capture::V4l2Source;
using sphered::capture::testing::FakeV4l2;

namespace {

CameraConfig cfg(const std::string& format = "auto") {
  CameraConfig c;
  c.backend = Backend::v4l2;
  c.v4l2.device = "/dev/video9";
  c.v4l2.width = 64;
  c.v4l2.height = 48;
  c.v4l2.buffer_count = 4;
  c.v4l2.frame_rate_hz = 25;
  c.v4l2.pixel_format = format;
  c.reconnect_backoff_max_ms = 400;
  return c;
}

constexpr std::chrono::milliseconds kWait{200};

}  // namespace

TEST(V4l2Source, PrefersGreyAndConfiguresTheStream) {
  auto dev = std::make_shared<FakeV4l2>();
  dev->formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_GREY};
  V4l2Source src(cfg(), dev);
  src.start();
  EXPECT_EQ(src.pixel_format(), "GREY");
  EXPECT_EQ(src.width(), 64);
  EXPECT_EQ(src.height(), 48);
  EXPECT_TRUE(dev->streaming);
  EXPECT_EQ(dev->requested_count, 4u);
  EXPECT_EQ(dev->queued_count(), 4u);  // every buffer handed to the driver
  EXPECT_EQ(dev->mapped, 4);
  EXPECT_EQ(dev->fps_num, 1000u);  // 25 fps as timeperframe 1000/25000
  EXPECT_EQ(dev->fps_den, 25000u);
  EXPECT_TRUE(src.stats().connected);
}

TEST(V4l2Source, FallsBackToYuyvAndKeepsTheLuma) {
  auto dev = std::make_shared<FakeV4l2>();
  dev->formats = {V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV};
  dev->stride_pad = 16;
  V4l2Source src(cfg(), dev);
  src.start();
  EXPECT_EQ(src.pixel_format(), "YUYV");
  ASSERT_TRUE(dev->produce(77));
  auto f = src.next(kWait);
  ASSERT_TRUE(f.has_value());
  ASSERT_EQ(f->image.type(), CV_8UC1);
  ASSERT_EQ(f->image.size(), cv::Size(64, 48));
  EXPECT_EQ(cv::countNonZero(f->image != 77), 0);
  // Converted frames are copies: the buffer went straight back to the driver.
  EXPECT_EQ(dev->queued_count(), 4u);
}

TEST(V4l2Source, FormatProblemsAreStartupErrors) {
  {
    auto dev = std::make_shared<FakeV4l2>();
    dev->formats = {V4L2_PIX_FMT_YUYV};
    V4l2Source src(cfg("GREY"), dev);
    try {
      src.start();
      ADD_FAILURE() << "no StartupError";
    } catch (const StartupError& e) {
      EXPECT_NE(std::string(e.what()).find("offered: YUYV"), std::string::npos) << e.what();
    }
    EXPECT_EQ(dev->open_fds, 0);  // closed again
  }
  {
    auto dev = std::make_shared<FakeV4l2>();
    dev->formats = {V4L2_PIX_FMT_MJPEG};
    V4l2Source src(cfg(), dev);
    EXPECT_THROW(src.start(), StartupError);
  }
  {
    auto dev = std::make_shared<FakeV4l2>();
    dev->capture_cap = false;
    V4l2Source src(cfg(), dev);
    EXPECT_THROW(src.start(), StartupError);
  }
  {
    auto dev = std::make_shared<FakeV4l2>();
    dev->fixed_size = true;
    dev->width = 32;
    dev->height = 24;
    V4l2Source src(cfg(), dev);
    try {
      src.start();
      ADD_FAILURE() << "no StartupError";
    } catch (const StartupError& e) {
      EXPECT_NE(std::string(e.what()).find("driver offers 32x24"), std::string::npos) << e.what();
    }
    EXPECT_EQ(dev->open_fds, 0);
    EXPECT_EQ(dev->mapped, 0);
  }
}

TEST(V4l2Source, GreyFramesAreZeroCopyAndRequeuedWhenReleased) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  ASSERT_TRUE(dev->produce(10));
  auto held = src.next(kWait);
  ASSERT_TRUE(held.has_value());
  EXPECT_EQ(held->meta.status, FrameStatus::ok);
  EXPECT_EQ(held->image.at<std::uint8_t>(3, 3), 10);
  EXPECT_EQ(dev->queued_count(), 3u);  // the held buffer is not the driver's

  // The driver fills the other buffers; the held frame's pixels never change.
  for (int v = 11; v <= 13; ++v) {
    ASSERT_TRUE(dev->produce(static_cast<std::uint8_t>(v)));
    auto f = src.next(kWait);
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->image.at<std::uint8_t>(0, 0), v);
  }  // each of these is released at once and requeued
  EXPECT_EQ(cv::countNonZero(held->image != 10), 0);
  EXPECT_EQ(dev->queued_count(), 3u);

  held.reset();
  EXPECT_EQ(dev->queued_count(), 4u);
  EXPECT_EQ(src.stats().frames, 4u);
}

TEST(V4l2Source, CopiesOfAFrameShareOneBuffer) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  ASSERT_TRUE(dev->produce(5));
  auto f = src.next(kWait);
  ASSERT_TRUE(f.has_value());
  Frame copy = *f;
  f.reset();
  EXPECT_EQ(dev->queued_count(), 3u);  // still in use by the copy
  copy = Frame{};
  EXPECT_EQ(dev->queued_count(), 4u);
}

TEST(V4l2Source, RetriesEintrAndEagain) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  dev->poll_eintr = 2;
  dev->dqbuf_eintr = 1;
  dev->dqbuf_eagain = 2;  // woken but nothing to dequeue, twice
  ASSERT_TRUE(dev->produce(42));
  auto f = src.next(kWait);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->image.at<std::uint8_t>(0, 0), 42);
  EXPECT_EQ(src.stats().timeouts, 0u);
  EXPECT_TRUE(src.stats().errors.empty());
  EXPECT_GE(dev->count("poll"), 5);
}

TEST(V4l2Source, TimeoutIsNulloptAndCounted) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  EXPECT_FALSE(src.next(std::chrono::milliseconds(20)).has_value());
  EXPECT_FALSE(src.next(std::chrono::milliseconds(20)).has_value());
  EXPECT_EQ(src.stats().timeouts, 2u);
  EXPECT_TRUE(src.stats().connected);
}

TEST(V4l2Source, BadBuffersAreIncompleteFramesAndRequeued) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  ASSERT_TRUE(dev->produce(1, V4L2_BUF_FLAG_ERROR));
  auto f = src.next(kWait);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.status, FrameStatus::incomplete);
  EXPECT_NE(f->meta.error.find("V4L2_BUF_FLAG_ERROR"), std::string::npos);
  ASSERT_TRUE(dev->produce(1, 0, 100));  // 100 of 3072 bytes
  f = src.next(kWait);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.status, FrameStatus::incomplete);
  EXPECT_NE(f->meta.error.find("short frame: 100 of 3072"), std::string::npos) << f->meta.error;
  EXPECT_EQ(dev->queued_count(), 4u);
  const SourceStats s = src.stats();
  EXPECT_EQ(s.incomplete, 2u);
  EXPECT_EQ(s.errors.at("buffer_error"), 1u);
  EXPECT_EQ(s.errors.at("short_frame"), 1u);
}

TEST(V4l2Source, DriverSequenceGapsAreCounted) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  ASSERT_TRUE(dev->produce(1));
  ASSERT_TRUE(src.next(kWait).has_value());
  ASSERT_TRUE(dev->produce(1, 0, 0, 3));  // the driver lost two frames
  auto f = src.next(kWait);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.sequence, 1u);         // sphered's own counter has no gap
  EXPECT_EQ(f->meta.source_frame_id, 4u);  // the driver's has
  EXPECT_EQ(src.stats().errors.at("driver_dropped"), 2u);
}

TEST(V4l2Source, StopStreamsOffUnmapsAndCloses) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  src.stop();
  EXPECT_EQ(dev->count("STREAMOFF"), 1);
  EXPECT_EQ(dev->count("munmap"), 4);
  EXPECT_EQ(dev->mapped, 0);
  EXPECT_EQ(dev->open_fds, 0);
  EXPECT_FALSE(src.stats().connected);
  src.stop();  // idempotent
  EXPECT_EQ(dev->count("STREAMOFF"), 1);
  EXPECT_EQ(dev->count("close"), 1);
}

TEST(V4l2Source, StopWaitsForFramesStillInUseBeforeUnmapping) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  ASSERT_TRUE(dev->produce(200));
  auto held = src.next(kWait);
  ASSERT_TRUE(held.has_value());
  src.stop();
  EXPECT_EQ(dev->count("STREAMOFF"), 1);
  EXPECT_EQ(dev->mapped, 4);  // the pipeline still reads one
  EXPECT_EQ(held->image.at<std::uint8_t>(10, 10), 200);
  const int qbufs = dev->count("QBUF");
  held.reset();
  EXPECT_EQ(dev->count("QBUF"), qbufs);  // not requeued after STREAMOFF
  EXPECT_EQ(dev->mapped, 0);
  EXPECT_EQ(dev->open_fds, 0);
}

TEST(V4l2Source, UnpluggedDeviceIsReopenedWithBackoff) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  dev->unplugged = true;
  EXPECT_FALSE(src.next(kWait).has_value());
  SourceStats s = src.stats();
  EXPECT_FALSE(s.connected);
  EXPECT_EQ(s.errors.at("device_lost"), 1u);
  EXPECT_EQ(dev->open_fds, 0);
  // Still gone: the retry fails and is counted, no busy loop.
  dev->unplugged = false;
  dev->present = false;
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(src.next(kWait).has_value());
  EXPECT_GE(src.stats().errors.at("open_failed"), 1u);
  const int opens = dev->count("open");
  EXPECT_LE(opens, 4);
  // Back: reopened, streaming, counted as one reconnect.
  dev->present = true;
  std::optional<Frame> f;
  for (int i = 0; i < 10 && !f; ++i) {
    dev->produce(9);
    f = src.next(kWait);
  }
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->image.at<std::uint8_t>(0, 0), 9);
  s = src.stats();
  EXPECT_TRUE(s.connected);
  EXPECT_EQ(s.reconnects, 1u);
}

TEST(V4l2Source, AbsentAtStartIsRetriedNotFatal) {
  auto dev = std::make_shared<FakeV4l2>();
  dev->present = false;
  V4l2Source src(cfg(), dev);
  EXPECT_NO_THROW(src.start());
  EXPECT_FALSE(src.stats().connected);
  EXPECT_NE(src.stats().last_error.find("cannot open /dev/video9"), std::string::npos);
  dev->present = true;
  std::optional<Frame> f;
  for (int i = 0; i < 10 && !f; ++i) {
    dev->produce(3);
    f = src.next(kWait);
  }
  ASSERT_TRUE(f.has_value());
  EXPECT_TRUE(src.stats().connected);
}

TEST(V4l2Source, ReopenRestartsTheStream) {
  auto dev = std::make_shared<FakeV4l2>();
  V4l2Source src(cfg(), dev);
  src.start();
  src.reopen();
  EXPECT_EQ(dev->count("STREAMOFF"), 1);
  EXPECT_EQ(dev->count("STREAMON"), 2);
  EXPECT_EQ(dev->open_fds, 1);
  EXPECT_EQ(dev->mapped, 4);
  ASSERT_TRUE(dev->produce(8));
  EXPECT_TRUE(src.next(kWait).has_value());
}
