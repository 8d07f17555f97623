#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <optional>
#include <thread>

#include "runtime/frame_slot.hpp"

using namespace sphered;

namespace {
// A frame whose keepalive counts its release, like a backend buffer lease.
Frame frame(std::uint64_t seq, std::atomic<int>* released = nullptr) {
  Frame f;
  f.image = cv::Mat(4, 4, CV_8UC1, cv::Scalar(static_cast<double>(seq)));
  f.meta.sequence = seq;
  if (released)
    f.keepalive = std::shared_ptr<void>(new int(0), [released](void* p) {
      delete static_cast<int*>(p);
      ++*released;
    });
  return f;
}
constexpr std::chrono::milliseconds kShort{10};
}  // namespace

TEST(FrameSlot, LatestFrameWinsAndDropsAreCounted) {
  FrameSlot slot;
  std::atomic<int> released{0};
  slot.put(frame(1, &released));
  slot.put(frame(2, &released));
  EXPECT_EQ(released, 1);  // frame 1 dropped: its buffer is handed back at once
  slot.put(frame(3, &released));
  EXPECT_EQ(released, 2);
  auto f = slot.take(kShort);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.sequence, 3u);
  EXPECT_EQ(slot.dropped(), 2u);
  EXPECT_EQ(slot.put_count(), 3u);
  EXPECT_EQ(slot.taken(), 1u);
  EXPECT_FALSE(slot.take(kShort).has_value());  // nothing pending any more
}

TEST(FrameSlot, FrameInUseIsNeverOverwrittenOrReleased) {
  FrameSlot slot;
  std::atomic<int> released{0};
  slot.put(frame(1, &released));
  auto in_use = slot.take(kShort);
  ASSERT_TRUE(in_use.has_value());
  for (std::uint64_t s = 2; s < 6; ++s) slot.put(frame(s, &released));
  // Frames 2..4 were dropped, frame 5 is pending; the one being measured is untouched.
  EXPECT_EQ(released, 3);
  EXPECT_EQ(in_use->meta.sequence, 1u);
  EXPECT_EQ(in_use->image.at<std::uint8_t>(0, 0), 1);
  EXPECT_EQ(slot.dropped(), 3u);  // a frame taken by the worker is not a drop
  in_use.reset();
  EXPECT_EQ(released, 4);
  EXPECT_EQ(slot.take(kShort)->meta.sequence, 5u);
}

TEST(FrameSlot, DroppedFrameIsReleasedOutsideTheLock) {
  // A backend's release hook may call back into the runtime; releasing under
  // the slot's mutex would deadlock it. A second thread probes the lock from
  // inside the hook: it must be free (a regression fails here, not by hanging).
  FrameSlot slot;
  bool hook_ran = false;
  std::optional<std::uint64_t> seen;
  Frame f = frame(1);
  f.keepalive = std::shared_ptr<void>(new int(0), [&](void* p) {
    delete static_cast<int*>(p);
    hook_ran = true;
    std::thread([&] { seen = slot.dropped_if_unlocked(); }).join();
  });
  slot.put(std::move(f));
  slot.put(frame(2));
  ASSERT_TRUE(hook_ran);
  ASSERT_TRUE(seen.has_value()) << "the dropped frame was released while the slot's lock was held";
  EXPECT_EQ(*seen, 1u);
}

TEST(FrameSlot, TakeWaitsForAFrame) {
  FrameSlot slot;
  auto taker = std::async(std::launch::async, [&] { return slot.take(std::chrono::seconds(10)); });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  slot.put(frame(7));
  auto f = taker.get();
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.sequence, 7u);
}

TEST(FrameSlot, CloseWakesTheTakerAndRefusesFrames) {
  FrameSlot slot;
  std::atomic<int> released{0};
  auto taker = std::async(std::launch::async, [&] { return slot.take(std::chrono::seconds(30)); });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  slot.close();
  ASSERT_EQ(taker.wait_for(std::chrono::seconds(5)), std::future_status::ready);
  EXPECT_FALSE(taker.get().has_value());
  EXPECT_FALSE(slot.put(frame(1, &released)));
  EXPECT_EQ(released, 1);
}

TEST(FrameSlot, CloseReleasesThePendingFrame) {
  FrameSlot slot;
  std::atomic<int> released{0};
  slot.put(frame(1, &released));
  slot.close();
  EXPECT_EQ(released, 1);
  EXPECT_FALSE(slot.take(kShort).has_value());
  EXPECT_EQ(slot.dropped(), 0u);
}
