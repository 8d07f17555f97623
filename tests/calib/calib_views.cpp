#include "calib_views.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>
#include <opencv2/imgcodecs.hpp>

namespace calibtest {

namespace fs = std::filesystem;
using namespace sphered;

CameraModel paper_camera() {
  CameraModel c;
  c.fx = 2303.012, c.fy = 2303.633, c.cx = 1344.870, c.cy = 1010.973;
  c.dist = {-0.123, 0.132, -0.000382, -0.000755, 0.027};
  c.image_size = cv::Size(2592, 1944);
  return c;
}

sim::BoardGeometry paper_board() { return {10, 7, 10.0, 10.0}; }
calib::BoardSpec paper_spec() { return {10, 7, 10.0}; }

sim::BoardSceneSpec paper_scene(const sim::BoardPose& pose, int index) {
  sim::BoardSceneSpec s;
  s.camera = paper_camera();
  s.size = {2592, 1944};
  s.board = paper_board();
  s.pose = pose;
  s.blur_sigma_px = 1.0;
  s.noise_sigma = 2.0;
  s.seed = 1000 + static_cast<std::uint64_t>(index);
  return s;
}

namespace {
// Bump when the renderer or the scene changes so stale caches are redrawn.
constexpr const char* kStamp = "paper-views v4 seed 42 blur 1.0 noise 2.0 n 30";
}  // namespace

const ViewFiles& paper_views() {
  static const ViewFiles files = [] {
    ViewFiles v;
    v.poses = sim::spread_board_poses(paper_camera(), {2592, 1944}, paper_board(), kViews, 42);
    const fs::path dir = fs::path(SPHERED_BINARY_DIR) / "tests" / "calib" / "data" / "paper-views";
    v.dir = dir.string();
    for (int i = 0; i < kViews; ++i) v.paths.push_back((dir / fmt::format("view_{:02d}.png", i)).string());
    auto valid = [&] {
      std::ifstream f(dir / "STAMP");
      std::string s;
      std::getline(f, s);
      return s == kStamp;
    };
    // The stamp names the scene; re-rendering the first view catches a
    // renderer that changed without the stamp being bumped.
    auto fresh = [&] {
      if (!valid()) return false;
      const cv::Mat cached = cv::imread(v.paths[0], cv::IMREAD_GRAYSCALE);
      const cv::Mat now = sim::render_checkerboard(paper_scene(v.poses[0], 0)).image;
      return !cached.empty() && cached.size() == now.size() && cv::norm(cached, now, cv::NORM_INF) == 0;
    };
    if (fresh()) return v;
    // One process renders while the others wait on the lock (ctest -j runs
    // several test processes at once).
    fs::create_directories(dir.parent_path());
    const int lock = ::open((dir.string() + ".lock").c_str(), O_CREAT | O_RDWR, 0644);
    if (lock >= 0) ::flock(lock, LOCK_EX);
    if (!fresh()) {
      fs::remove_all(dir);
      fs::create_directories(dir);
      for (int i = 0; i < kViews; ++i) {
        const sim::RenderedBoard r = sim::render_checkerboard(paper_scene(v.poses[static_cast<std::size_t>(i)], i));
        EXPECT_TRUE(r.truth.fully_visible) << "view " << i;
        cv::imwrite(v.paths[static_cast<std::size_t>(i)], r.image, {cv::IMWRITE_PNG_COMPRESSION, 1});
      }
      std::ofstream(dir / "STAMP") << kStamp << "\n";
    }
    if (lock >= 0) ::close(lock);  // releases the lock
    if (!valid()) ADD_FAILURE() << "could not create the view cache " << dir;
    return v;
  }();
  return files;
}

std::string scratch_dir(const std::string& name) {
  const fs::path d =
      fs::path(SPHERED_BINARY_DIR) / "tests" / "calib" / "scratch" / fmt::format("{}.{}", name, ::getpid());
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

void link_views(const ViewFiles& v, const std::string& dir, int first, int count) {
  for (int i = first; i < first + count; ++i) {
    const fs::path src = v.paths[static_cast<std::size_t>(i)];
    const fs::path dst = fs::path(dir) / src.filename();
    std::error_code ec;
    fs::create_symlink(src, dst, ec);
    if (ec) fs::copy_file(src, dst, fs::copy_options::overwrite_existing);
  }
}

}  // namespace calibtest
