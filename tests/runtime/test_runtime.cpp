// The live runtime with real parts: the sim and folder sources and the real
// Pipeline (a delay or a throw is added around it only where a test needs a
// slow or failing measurement).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "app/config.hpp"
#include "app/daemon.hpp"
#include "measure/pipeline.hpp"
#include "runtime/runtime.hpp"
#include "capture/frame_source_factory.hpp"
#include "sim/renderer.hpp"

using namespace sphered;
namespace fs = std::filesystem;

namespace {

const std::string kConfig = R"(
calibration:
  camera_matrix: [[500, 0, 159.5], [0, 500, 119.5], [0, 0, 1]]
  image_size: [320, 240]
sphere:
  radius_mm: 10
output:
  stats_interval_s: 0
camera:
  frame_timeout_ms: 100
  reopen_after_ms: 300
  sim:
    supersample: 4
    noise_sigma: 1
    spheres: [{center_mm: [5, -3, 250]}]
)";

Config config(const std::string& extra_camera = "  backend: sim\n  fps: 100\n") {
  Config c = parse_config(kConfig + extra_camera);
  resolve_sim_radius(c.camera, c.pipeline.radius_mm);
  return c;
}

MeasureFn pipeline_of(const Config& cfg) {
  auto pipeline = std::make_shared<Pipeline>(cfg.calibration, cfg.pipeline);
  return [pipeline](const Frame& f) { return pipeline->measure(f); };
}

template <class Pred>
bool wait_for(Pred p, std::chrono::milliseconds limit = std::chrono::milliseconds(5000)) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < until) {
    if (p()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return p();
}

struct Harness {
  ResultStore results;
  StatusBoard status;
  MeasurementControl control;
  std::vector<std::shared_ptr<const PublishedResult>> seen;
  std::mutex mu;
  Harness() {
    results.add_listener([this](const std::shared_ptr<const PublishedResult>& r) {
      std::lock_guard lk(mu);
      seen.push_back(r);
    });
  }
  std::size_t count() {
    std::lock_guard lk(mu);
    return seen.size();
  }
};

}  // namespace

TEST(Runtime, PublishesOneResultPerFrameInOrder) {
  const Config cfg = config();
  Harness h;
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, pipeline_of(cfg));
  rt.start();
  ASSERT_TRUE(wait_for([&] { return h.count() >= 10; }));
  rt.stop();
  EXPECT_TRUE(rt.first_frame_seen());
  EXPECT_GT(rt.last_processed_ns(), 0);
  std::lock_guard lk(h.mu);
  for (std::size_t i = 0; i < h.seen.size(); ++i) {
    EXPECT_EQ(h.seen[i]->result_seq, i + 1);
    if (i) {
      EXPECT_GT(h.seen[i]->measurement.frame.sequence, h.seen[i - 1]->measurement.frame.sequence);
    }
    EXPECT_GE(h.seen[i]->latency_us, 0);
  }
  const Measurement& m = h.seen.back()->measurement;
  ASSERT_EQ(m.status, MeasureStatus::ok) << m.error;
  ASSERT_EQ(m.spheres.size(), 1u);
  EXPECT_TRUE(m.spheres[0].valid) << m.spheres[0].reason;
  EXPECT_LT(cv::norm(m.spheres[0].position_mm - cv::Vec3d(5, -3, 250)), 1.0);
  const StatusSnapshot s = h.status.snapshot();
  EXPECT_EQ(s.frames_measured, h.seen.size());
  EXPECT_GE(s.frames_received, s.frames_measured);
  EXPECT_EQ(s.error, ErrorCode::none) << s.last_error_text;
  EXPECT_GT(s.processing_ms_max, 0);
  EXPECT_FALSE(s.running);
  const RuntimeReport r = rt.report_total();
  EXPECT_GT(r.fps, 0);
  EXPECT_GT(r.latency_ms_p99, 0);
  EXPECT_GE(r.latency_ms_max, r.latency_ms_p50);
}

TEST(Runtime, SlowMeasurementDropsFramesAndTheLatestWins) {
  const Config cfg = config();
  Harness h;
  auto pipeline = std::make_shared<Pipeline>(cfg.calibration, cfg.pipeline);
  MeasureFn slow = [pipeline](const Frame& f) {
    std::this_thread::sleep_for(std::chrono::milliseconds(40));  // 25/s against 100 fps
    return pipeline->measure(f);
  };
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, slow);
  rt.start();
  ASSERT_TRUE(wait_for([&] { return h.count() >= 6; }));
  rt.stop();
  const StatusSnapshot s = h.status.snapshot();
  EXPECT_GT(s.frames_dropped, 0u);
  // Every frame received was dropped, measured, or was still pending at stop.
  const std::uint64_t accounted = s.frames_dropped + s.frames_measured;
  EXPECT_LE(accounted, s.frames_received);
  EXPECT_GE(accounted + 1, s.frames_received);
  std::lock_guard lk(h.mu);
  bool gap = false;
  for (std::size_t i = 1; i < h.seen.size(); ++i)
    gap |= h.seen[i]->measurement.frame.sequence > h.seen[i - 1]->measurement.frame.sequence + 1;
  EXPECT_TRUE(gap) << "results should skip frames that waited behind a slow measurement";
}

namespace {
class FolderRuntime : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("sphered_rt_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // One real frame of the scene, rendered once.
    Config c = config();
    sim::SceneSpec scene = c.camera.sim.scene;
    cv::imwrite((dir_ / "a.png").string(), sim::render_spheres(scene).image);
  }
  void TearDown() override { fs::remove_all(dir_); }
  Config folder_config(bool loop, double fps) const {
    return config("  backend: folder\n  folder: {path: " + dir_.string() + ", loop: " + (loop ? "true" : "false") +
                  "}\n  fps: " + std::to_string(fps) + "\n");
  }
  fs::path dir_;
};
}  // namespace

TEST_F(FolderRuntime, CorruptFramesPublishErrorResults) {
  std::ofstream(dir_ / "b_broken.png") << "not an image";
  const Config cfg = folder_config(true, 50);
  Harness h;
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, pipeline_of(cfg));
  rt.start();
  ASSERT_TRUE(wait_for([&] { return h.count() >= 6; }));
  rt.stop();
  std::lock_guard lk(h.mu);
  int ok = 0, corrupt = 0;
  for (const auto& r : h.seen) {
    if (r->measurement.frame.name == "b_broken.png") {
      ++corrupt;
      EXPECT_EQ(r->measurement.status, MeasureStatus::error);
      EXPECT_NE(r->measurement.error.find("frame corrupt"), std::string::npos) << r->measurement.error;
    } else {
      ok += r->measurement.status == MeasureStatus::ok;
    }
  }
  EXPECT_GE(corrupt, 2);
  EXPECT_GE(ok, 2);
  const StatusSnapshot s = h.status.snapshot();
  EXPECT_GE(s.frames_corrupt, 2u);
  // Every frame received was published (measured or as an error result), dropped, or pending at stop.
  // (frames_corrupt counts arrivals, so a corrupt frame can also be a dropped one.)
  const std::uint64_t accounted = h.seen.size() + s.frames_dropped;
  EXPECT_LE(accounted, s.frames_received);
  EXPECT_GE(accounted + 1, s.frames_received);  // one may still have been pending at stop
}

TEST_F(FolderRuntime, StalledCameraIsReportedThenReopened) {
  const Config cfg = folder_config(false, 50);  // one frame, then silence
  Harness h;
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, pipeline_of(cfg));
  rt.start();
  ASSERT_TRUE(wait_for([&] { return h.status.snapshot().error == ErrorCode::frame_timeout; }));
  EXPECT_FALSE(h.status.camera_ok.load());
  EXPECT_NE(h.status.snapshot().last_error_text.find("no frame for"), std::string::npos);
  EXPECT_EQ(h.status.frames_received.load(), 1u);
  // After camera.reopen_after_ms the source is reopened and plays again.
  ASSERT_TRUE(wait_for([&] { return h.status.frames_received.load() >= 2; }));
  rt.stop();
  EXPECT_GE(rt.report_total().stall_reopens, 1u);
  EXPECT_GE(h.status.snapshot().reconnects, 1u);
}

TEST(Runtime, TriggerModeMeasuresOnlyTriggeredFrames) {
  const Config cfg = config();
  Harness h;
  h.control.set_trigger_mode(true);
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, pipeline_of(cfg));
  rt.start();
  ASSERT_TRUE(wait_for([&] { return rt.report(false).skipped >= 5; }));
  EXPECT_EQ(h.count(), 0u);
  h.control.trigger(4711);
  ASSERT_TRUE(wait_for([&] { return h.count() >= 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  rt.stop();
  std::lock_guard lk(h.mu);
  ASSERT_EQ(h.seen.size(), 1u);
  EXPECT_EQ(h.seen[0]->measurement.trigger_tag, 4711);
}

TEST(Runtime, AThrowingMeasurementIsAnInternalErrorResult) {
  const Config cfg = config();
  Harness h;
  MeasureFn broken = [](const Frame&) -> Measurement { throw std::logic_error("boom"); };
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, broken);
  rt.start();
  ASSERT_TRUE(wait_for([&] { return h.count() >= 3; }));  // it keeps going
  rt.stop();
  const auto last = h.results.latest();
  EXPECT_EQ(last->measurement.status, MeasureStatus::error);
  EXPECT_NE(last->measurement.error.find("boom"), std::string::npos);
  EXPECT_EQ(h.status.snapshot().error, ErrorCode::internal);
}

TEST(Runtime, StartupErrorFromTheSourcePropagates) {
  Config cfg = config("  backend: folder\n  folder: {path: /nonexistent/sphered}\n");
  Harness h;
  Runtime rt(runtime_options(cfg), make_frame_source(cfg.camera), h.results, h.status, h.control, pipeline_of(cfg));
  EXPECT_THROW(rt.start(), StartupError);
}
