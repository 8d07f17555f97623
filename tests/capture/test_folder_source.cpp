#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "capture/folder/folder_source.hpp"
#include "sphered/error.hpp"

using namespace sphered;
using sphered::capture::FolderSource;
namespace fs = std::filesystem;

namespace {

class FolderSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("sphered_folder_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // Written out of order: play order is by name.
    write("b.png", 20);
    write("a.png", 10);
    write("c.pgm", 30);
    std::ofstream(dir_ / "d_corrupt.png") << "this is not a PNG";
    std::ofstream(dir_ / "notes.txt") << "ignored";
  }
  void TearDown() override { fs::remove_all(dir_); }

  void write(const std::string& name, int value) {
    cv::imwrite((dir_ / name).string(), cv::Mat(24, 32, CV_8UC1, cv::Scalar(value)));
  }
  CameraConfig cfg(bool loop) const {
    CameraConfig c;
    c.backend = Backend::folder;
    c.fps = 500;
    c.folder.path = dir_.string();
    c.folder.loop = loop;
    return c;
  }
  static std::optional<Frame> next_frame(FolderSource& s) {
    for (int i = 0; i < 50; ++i)
      if (auto f = s.next(std::chrono::milliseconds(50))) return f;
    return std::nullopt;
  }

  fs::path dir_;
};

}  // namespace

TEST_F(FolderSourceTest, PlaysInNameOrderAndLoops) {
  FolderSource src(cfg(true));
  src.start();
  const int expected[] = {10, 20, 30, -1, 10, 20};
  const char* names[] = {"a.png", "b.png", "c.pgm", "d_corrupt.png", "a.png", "b.png"};
  for (int i = 0; i < 6; ++i) {
    auto f = next_frame(src);
    ASSERT_TRUE(f.has_value()) << i;
    EXPECT_EQ(f->meta.sequence, static_cast<std::uint64_t>(i));
    EXPECT_EQ(f->meta.name, names[i]);
    if (expected[i] < 0) {
      EXPECT_EQ(f->meta.status, FrameStatus::corrupt);
      EXPECT_NE(f->meta.error.find("d_corrupt.png"), std::string::npos) << f->meta.error;
      EXPECT_TRUE(f->image.empty());
    } else {
      EXPECT_EQ(f->meta.status, FrameStatus::ok);
      ASSERT_EQ(f->image.type(), CV_8UC1);
      EXPECT_EQ(f->image.at<std::uint8_t>(5, 5), expected[i]);
    }
  }
  const SourceStats s = src.stats();
  EXPECT_EQ(s.frames, 6u);
  EXPECT_EQ(s.corrupt, 1u);
  EXPECT_EQ(s.errors.at("decode_failed"), 1u);
  EXPECT_TRUE(s.connected);
}

TEST_F(FolderSourceTest, OnePassThenNothing) {
  FolderSource src(cfg(false));
  src.start();
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(next_frame(src).has_value()) << i;
  EXPECT_FALSE(src.next(std::chrono::milliseconds(30)).has_value());
  EXPECT_FALSE(src.next(std::chrono::milliseconds(30)).has_value());
  EXPECT_GE(src.stats().timeouts, 2u);
  // A reopen (what the runtime does after a stall) plays the folder again.
  src.reopen();
  auto f = next_frame(src);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.name, "a.png");
}

TEST_F(FolderSourceTest, PicksUpChangesAtTheNextPass) {
  FolderSource src(cfg(true));
  src.start();
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(next_frame(src).has_value());
  fs::remove(dir_ / "a.png");
  write("0_new.png", 99);
  auto f = next_frame(src);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.name, "0_new.png");
  EXPECT_EQ(f->image.at<std::uint8_t>(0, 0), 99);
  f = next_frame(src);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.name, "b.png");
}

TEST_F(FolderSourceTest, MissingFolderIsAStartupError) {
  CameraConfig c = cfg(true);
  c.folder.path = (dir_ / "nope").string();
  FolderSource src(c);
  EXPECT_THROW(src.start(), StartupError);
}

TEST_F(FolderSourceTest, RemovedFolderStopsDeliveryAndIsReported) {
  FolderSource src(cfg(true));
  src.start();
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(next_frame(src).has_value());
  fs::remove_all(dir_);
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(src.next(std::chrono::milliseconds(20)).has_value());
  const SourceStats s = src.stats();
  EXPECT_FALSE(s.connected);
  EXPECT_GE(s.errors.at("folder_unreadable"), 1u);
  EXPECT_NE(s.last_error.find("cannot read folder"), std::string::npos) << s.last_error;
  // Back again: delivery resumes without a restart.
  fs::create_directories(dir_);
  write("z.png", 77);
  auto f = next_frame(src);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->meta.name, "z.png");
}
