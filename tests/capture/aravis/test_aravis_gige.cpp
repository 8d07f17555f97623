// The Aravis backend against a real GigE Vision device on loopback: Aravis'
// own ArvGvFakeCamera (through sphered_fake_gige), opened by IP 127.0.0.1,
// serving simulator frames at 2592x1944 over real GVCP/GVSP.
//
// The fake camera binds the fixed GVCP port, so these tests share the ctest
// resource lock "gige_fake_camera" and never run in parallel.
#include <gtest/gtest.h>

#include <chrono>
#include <optional>
#include <thread>
#include <vector>

#include "fake_gige_camera.hpp"
#include "sphered/capture/frame_source.hpp"
#include "capture/frame_source_factory.hpp"
#include "sphered/error.hpp"
#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"

using namespace sphered;
using namespace std::chrono_literals;

namespace {

constexpr int kW = 2592, kH = 1944;

sim::SceneSpec scene(cv::Vec3d shift = {0, 0, 0}) {
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.size = {kW, kH};
  s.spheres = {{cv::Vec3d(60, 20, 300) + shift, 14},
               {cv::Vec3d(-80, -30, 310) + shift, 14},
               {cv::Vec3d(0, 45, 290) + shift, 14}};
  s.blur_sigma_px = 1.2;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = 11;
  return s;
}

// Rendering 2592x1944 with supersampling is the slowest part: once per scene.
const sim::RenderedFrame& rendered() {
  static const sim::RenderedFrame r = sim::render_spheres(scene());
  return r;
}
const sim::RenderedFrame& rendered_shifted() {
  static const sim::RenderedFrame r = sim::render_spheres(scene({15, -10, 5}));
  return r;
}

fake_gige::Options fake_options(double loss = 0) {
  fake_gige::Options o;
  o.address = "127.0.0.1";
  o.serial = "SPHERED-TEST";
  o.sensor = {kW, kH};
  o.gvsp_loss_ratio = loss;
  return o;
}

// The GVCP port is machine-wide: ctest's resource lock serialises this
// binary's tests, but another ctest run on the same host (another build
// tree) may hold the port for a while. Wait for it rather than fail.
std::unique_ptr<fake_gige::FakeGigeCamera> open_fake_camera(const fake_gige::Options& o, const cv::Mat& image) {
  const auto end = std::chrono::steady_clock::now() + 60s;
  for (;;) {
    try {
      return std::make_unique<fake_gige::FakeGigeCamera>(o, image);
    } catch (const StartupError&) {
      if (std::chrono::steady_clock::now() > end) throw;
      std::this_thread::sleep_for(500ms);
    }
  }
}

CameraConfig gige_config() {
  CameraConfig c;
  c.backend = Backend::aravis;
  c.reconnect_backoff_max_ms = 1000;
  c.aravis.device = "127.0.0.1";  // by IP: discovery is not needed (nor reliable on multi-homed hosts)
  c.aravis.exposure_us = 5000;
  c.aravis.gain_db = 3;
  c.aravis.frame_rate_hz = 25;
  c.aravis.buffer_count = 4;
  return c;
}

std::optional<Frame> next_frame(FrameSource& src, std::chrono::milliseconds total) {
  const auto end = std::chrono::steady_clock::now() + total;
  while (std::chrono::steady_clock::now() < end) {
    if (auto f = src.next(250ms)) return f;
  }
  return std::nullopt;
}

bool same_pixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

PipelineParams pipeline_params() {
  PipelineParams p;
  p.radius_mm = 14;
  return p;
}

// Every valid sphere matched to its ground truth. The bounds are the
// transport's concern (right image, right place), loose against the method's
// accuracy, which tests/measure checks; bit-identity with the in-memory
// measurement is asserted separately.
void expect_matches_truth(const Measurement& m, const std::vector<sim::SphereTruth>& truth) {
  ASSERT_EQ(m.status, MeasureStatus::ok) << m.error;
  ASSERT_EQ(m.spheres.size(), truth.size());
  for (const SphereResult& s : m.spheres) {
    EXPECT_TRUE(s.valid) << s.reason;
    const sim::SphereTruth* t = nullptr;
    for (const auto& tr : truth)
      if (cv::norm(tr.projected_center_px - s.center_px) < 2) t = &tr;
    ASSERT_NE(t, nullptr) << "no truth near " << s.center_px;
    EXPECT_LT(cv::norm(s.center_px - t->projected_center_px), 0.1) << s.center_px;
    EXPECT_LT(cv::norm(s.position_mm - t->center_mm), 0.5) << s.position_mm << " vs " << t->center_mm;
  }
}

}  // namespace

TEST(AravisGige, StreamsTheRenderedSceneAndMeasuresItsTruth) {
  const auto& r = rendered();
  auto cam_owner = open_fake_camera(fake_options(), r.image);
  fake_gige::FakeGigeCamera& cam = *cam_owner;
  CameraConfig cfg = gige_config();
  cfg.aravis.buffer_count = 8;  // the test holds 6 frames (each pins its buffer)
  auto src = make_aravis_source(cfg);
  src->start();
  ASSERT_TRUE(src->stats().connected) << src->stats().last_error;
  EXPECT_NE(src->describe().find("127.0.0.1"), std::string::npos) << src->describe();

  // The settings landed in the camera's registers.
  const auto regs = cam.registers();
  EXPECT_EQ(regs.width, static_cast<std::uint32_t>(kW));
  EXPECT_EQ(regs.height, static_cast<std::uint32_t>(kH));
  EXPECT_EQ(regs.exposure_us, 5000u);
  EXPECT_EQ(regs.frame_period_us, 40000u);
  EXPECT_EQ(regs.trigger_mode, 0u);
  EXPECT_EQ(regs.acquisition, 1u);

  Pipeline via_camera(scene().camera, pipeline_params());
  Pipeline direct(scene().camera, pipeline_params());
  Frame in_memory;
  in_memory.image = r.image;
  const Measurement reference = direct.measure(in_memory);

  // Every delivered frame, good or not, gets the next sequence number; the
  // good ones (a busy host can drop a packet even on loopback) must be
  // pixel-exact copies of what the camera rendered.
  std::vector<Frame> frames;
  std::uint64_t delivered = 0, not_ok = 0;
  const std::int64_t t_start_rt = now_realtime_ns();
  while (frames.size() < 6) {
    auto f = next_frame(*src, 3000ms);
    ASSERT_TRUE(f) << "no frame after " << frames.size() << ": " << src->stats().last_error;
    EXPECT_EQ(f->meta.sequence, delivered++);
    if (f->meta.status != FrameStatus::ok) {
      ASSERT_LT(++not_ok, 6u) << "loopback lost too many frames: " << f->meta.error;
      continue;
    }
    frames.push_back(std::move(*f));
  }
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    ASSERT_TRUE(same_pixels(f.image, r.image)) << "frame " << i << " differs from the rendered image";
    EXPECT_TRUE(f.keepalive) << "a zero-copy frame must own its buffer";
    if (i > 0) {
      const Frame& p = frames[i - 1];
      EXPECT_GT(f.meta.source_frame_id, p.meta.source_frame_id);
      EXPECT_GT(f.meta.t_monotonic_ns, p.meta.t_monotonic_ns);
      EXPECT_GT(f.meta.t_realtime_ns, p.meta.t_realtime_ns);
    }
    EXPECT_GT(f.meta.t_realtime_ns, t_start_rt - 1'000'000'000);
    EXPECT_LT(f.meta.t_realtime_ns, now_realtime_ns());
  }
  // Camera-side timestamps: 25 fps (40 ms) on average. Not per pair: a fake
  // camera scheduled late on a busy host catches up with a shorter interval
  // (24.8 ms seen under a parallel test run).
  const double mean_interval_ns =
      double(frames.back().meta.t_realtime_ns - frames.front().meta.t_realtime_ns) / double(frames.size() - 1);
  EXPECT_GT(mean_interval_ns, 35e6);
  const Measurement m = via_camera.measure(frames.back());
  expect_matches_truth(m, r.truth);
  // Bit-identical frames give bit-identical measurements.
  ASSERT_EQ(m.spheres.size(), reference.spheres.size());
  for (std::size_t i = 0; i < m.spheres.size(); ++i) {
    EXPECT_EQ(m.spheres[i].center_px, reference.spheres[i].center_px);
    EXPECT_EQ(m.spheres[i].position_mm, reference.spheres[i].position_mm);
  }

  const SourceStats st = src->stats();
  EXPECT_EQ(st.frames, delivered);
  EXPECT_EQ(st.incomplete + st.corrupt, not_ok);
  frames.clear();
  src->stop();
  EXPECT_FALSE(src->stats().connected);
  EXPECT_EQ(cam.registers().acquisition, 0u) << "stop() must stop the camera";
}

TEST(AravisGige, BufferIsRequeuedOnlyWhenThePipelineIsDoneWithIt) {
  const auto& a = rendered();
  const auto& b = rendered_shifted();
  auto cam_owner = open_fake_camera(fake_options(), a.image);
  fake_gige::FakeGigeCamera& cam = *cam_owner;
  CameraConfig cfg = gige_config();
  cfg.aravis.buffer_count = 3;
  auto src = make_aravis_source(cfg);
  src->start();

  // Hold every buffer of the pool, then change the scene.
  std::vector<Frame> held;
  for (int i = 0; i < 3; ++i) {
    auto f = next_frame(*src, 3000ms);
    ASSERT_TRUE(f);
    ASSERT_EQ(f->meta.status, FrameStatus::ok);
    held.push_back(std::move(*f));
  }
  cam.set_image(b.image);
  // No free buffer: the stream cannot deliver, and must not reuse ours.
  EXPECT_FALSE(src->next(400ms).has_value());
  for (const Frame& f : held) EXPECT_TRUE(same_pixels(f.image, a.image)) << "a held frame was overwritten";

  // Copies share the lease: the buffer comes back only with the last copy.
  Frame copy = held[0];
  held.clear();
  EXPECT_TRUE(same_pixels(copy.image, a.image));
  // Two buffers are back: the new scene flows again.
  bool saw_new_scene = false;
  for (int i = 0; i < 8 && !saw_new_scene; ++i) {
    auto f = next_frame(*src, 3000ms);
    ASSERT_TRUE(f);
    if (f->meta.status == FrameStatus::ok && same_pixels(f->image, b.image)) saw_new_scene = true;
  }
  EXPECT_TRUE(saw_new_scene);
  EXPECT_TRUE(same_pixels(copy.image, a.image));
  // The frames the camera sent while the pool was empty are counted as missed.
  EXPECT_GT(src->stats().errors["missed_frames"], 0u);

  // A frame may outlive the stream (stop, reconnect): still readable, then freed.
  std::optional<Frame> last;
  for (int i = 0; i < 8 && !(last && last->meta.status == FrameStatus::ok); ++i) last = next_frame(*src, 3000ms);
  ASSERT_TRUE(last && last->meta.status == FrameStatus::ok);
  src->stop();
  EXPECT_TRUE(same_pixels(last->image, b.image));
  last.reset();
  copy = Frame{};
  src.reset();
}

TEST(AravisGige, RegionAndSixteenBitFrameIdWrap) {
  // The fake camera's GVSP block id starts near 65400 and wraps 65535 -> 1.
  // A small region at 400 fps crosses the wrap within a second.
  const auto& r = rendered();
  auto cam_owner = open_fake_camera(fake_options(), r.image);
  fake_gige::FakeGigeCamera& cam = *cam_owner;
  CameraConfig cfg = gige_config();
  cfg.aravis.roi_x = 1024;
  cfg.aravis.roi_y = 512;
  cfg.aravis.roi_width = 256;
  cfg.aravis.roi_height = 128;
  cfg.aravis.frame_rate_hz = 400;
  cfg.aravis.buffer_count = 16;
  auto src = make_aravis_source(cfg);
  src->start();
  const auto regs = cam.registers();
  EXPECT_EQ(regs.x_offset, 1024u);
  EXPECT_EQ(regs.y_offset, 512u);
  EXPECT_EQ(regs.width, 256u);
  EXPECT_EQ(regs.height, 128u);

  const cv::Mat crop = r.image(cv::Rect(1024, 512, 256, 128));
  std::uint64_t first = 0, prev = 0;
  int n = 0;
  while (n < 400) {
    auto f = next_frame(*src, 3000ms);
    ASSERT_TRUE(f) << src->stats().last_error;
    if (f->meta.status != FrameStatus::ok) continue;  // loopback under load may drop one; ids must still rise
    ASSERT_TRUE(same_pixels(f->image, crop)) << "frame " << n;
    if (n == 0)
      first = f->meta.source_frame_id;
    else
      ASSERT_GT(f->meta.source_frame_id, prev);
    prev = f->meta.source_frame_id;
    ++n;
  }
  // 400 frames from a start above 65000 must have crossed 65535 without a jump.
  ASSERT_GT(first, 65000u);
  EXPECT_GT(prev, 65535u);
  const std::uint64_t delivered = src->stats().frames;
  // A wrong unwrap would be off by 65535; a frame lost whole on a busy host only by one.
  EXPECT_NEAR(static_cast<double>(prev - first + 1), static_cast<double>(delivered), 5.0)
      << "unwrapped ids must count the frames the camera sent";
}

TEST(AravisGige, LostPacketsGiveIncompleteFramesThatAreCountedNotMeasured) {
  const auto& r = rendered();
  // ~3600 GVSP packets per 2592x1944 frame: at this ratio about half the
  // frames lose a packet. The fake camera cannot resend, so resend is off.
  auto cam_owner = open_fake_camera(fake_options(0.0002), r.image);
  CameraConfig cfg = gige_config();
  cfg.aravis.packet_resend = false;
  auto src = make_aravis_source(cfg);
  src->start();

  Pipeline pipe(scene().camera, pipeline_params());
  int ok = 0, incomplete = 0, measured = 0;
  for (int i = 0; i < 30; ++i) {
    auto f = next_frame(*src, 3000ms);
    ASSERT_TRUE(f) << "the pool must keep flowing: " << src->stats().last_error;
    if (f->meta.status == FrameStatus::ok) {
      ++ok;
      ASSERT_TRUE(same_pixels(f->image, r.image)) << "a frame delivered ok must be complete";
      if (measured++ < 2) expect_matches_truth(pipe.measure(*f), r.truth);
    } else {
      ++incomplete;
      EXPECT_EQ(f->meta.status, FrameStatus::incomplete) << f->meta.error;
      EXPECT_TRUE(f->image.empty()) << "an incomplete frame must not be offered for measurement";
      EXPECT_FALSE(f->meta.error.empty());
    }
  }
  EXPECT_GT(ok, 0);
  EXPECT_GT(incomplete, 0);
  const SourceStats st = src->stats();
  EXPECT_EQ(st.incomplete, static_cast<std::uint64_t>(incomplete));
  std::uint64_t by_kind = 0;
  for (const auto& [kind, count] : st.errors)
    if (kind != "missed_frames") by_kind += count;
  EXPECT_EQ(by_kind, static_cast<std::uint64_t>(incomplete)) << "every failed buffer counted by kind";
  EXPECT_EQ(st.frames, 30u);
}

TEST(AravisGige, SettingsOutsideTheCameraRangeAreStartupErrors) {
  auto cam_owner = open_fake_camera(fake_options(), rendered().image);
  auto expect_startup_error = [](CameraConfig cfg, const std::string& needle) {
    auto src = make_aravis_source(cfg);
    try {
      src->start();
      ADD_FAILURE() << "start() accepted a bad setting (" << needle << ")";
    } catch (const StartupError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  CameraConfig c = gige_config();
  c.aravis.exposure_us = 5e7;  // the fake camera allows 10 us .. 10 s
  expect_startup_error(c, "camera.exposure_us");
  c = gige_config();
  c.aravis.roi_x = 100;
  c.aravis.roi_width = kW;
  expect_startup_error(c, "does not fit the 2592x1944 sensor");
  c = gige_config();
  c.aravis.gain_db = 99;
  expect_startup_error(c, "camera.gain_db");
  c = gige_config();
  c.aravis.trigger = Trigger::line;
  c.aravis.trigger_line = "Line7";
  expect_startup_error(c, "Line0");  // the message lists the camera's sources
  c = gige_config();
  c.aravis.buffer_count = 100;  // the config's own rule (2..64), checked once for file and code alike
  expect_startup_error(c, "camera.buffer_count = 100: must be in [2, 64]");
}

TEST(AravisGige, SoftwareTriggerModeIsConfigured) {
  auto cam_owner = open_fake_camera(fake_options(), rendered().image);
  fake_gige::FakeGigeCamera& cam = *cam_owner;
  CameraConfig cfg = gige_config();
  cfg.aravis.trigger = Trigger::software;
  auto src = make_aravis_source(cfg);
  src->start();
  const auto regs = cam.registers();
  EXPECT_EQ(regs.trigger_mode, 1u);
  // Nothing comes without a trigger...
  EXPECT_FALSE(src->next(600ms).has_value());
  const std::uint64_t before = src->stats().frames;
  // ...and one frame per trigger.
  src->software_trigger();
  auto f = next_frame(*src, 3000ms);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->meta.status, FrameStatus::ok);
  EXPECT_GT(src->stats().frames, before);
}

TEST(AravisGige, ControlLostIsReportedAndTheBackendReconnectsWithItsSettings) {
  const auto& a = rendered();
  const auto& b = rendered_shifted();
  auto cam = open_fake_camera(fake_options(), a.image);
  CameraConfig cfg = gige_config();
  cfg.aravis.exposure_us = 3000;
  cfg.aravis.frame_rate_hz = 20;
  cfg.aravis.roi_y = 8;
  cfg.aravis.roi_height = kH - 16;
  auto src = make_aravis_source(cfg);
  src->start();
  auto f = next_frame(*src, 3000ms);
  ASSERT_TRUE(f);
  const std::uint64_t id_before = f->meta.source_frame_id;
  const std::uint64_t seq_before = f->meta.sequence;
  f.reset();

  // Kill the camera mid-stream. The GigE heartbeat notices within seconds.
  cam.reset();
  const auto t_kill = std::chrono::steady_clock::now();
  while (src->stats().connected && std::chrono::steady_clock::now() - t_kill < 20s) src->next(200ms);
  SourceStats st = src->stats();
  ASSERT_FALSE(st.connected) << "control-lost was not reported";
  EXPECT_EQ(st.errors["control_lost"], 1u);
  EXPECT_NE(st.last_error.find("control lost"), std::string::npos) << st.last_error;

  // A fresh camera comes back on the same address with its default registers.
  cam = open_fake_camera(fake_options(), b.image);
  ASSERT_NE(cam->registers().exposure_us, 3000u);
  std::optional<Frame> g;
  const auto t_back = std::chrono::steady_clock::now();
  while (!g && std::chrono::steady_clock::now() - t_back < 20s) g = src->next(250ms);
  ASSERT_TRUE(g) << "no reconnect: " << src->stats().last_error;
  st = src->stats();
  EXPECT_TRUE(st.connected);
  EXPECT_EQ(st.reconnects, 1u);

  // Every setting re-applied.
  const auto regs = cam->registers();
  EXPECT_EQ(regs.exposure_us, 3000u);
  EXPECT_EQ(regs.frame_period_us, 50000u);
  EXPECT_EQ(regs.y_offset, 8u);
  EXPECT_EQ(regs.height, static_cast<std::uint32_t>(kH - 16));
  EXPECT_EQ(regs.width, static_cast<std::uint32_t>(kW));
  EXPECT_EQ(regs.acquisition, 1u);

  ASSERT_EQ(g->meta.status, FrameStatus::ok);
  EXPECT_TRUE(same_pixels(g->image, b.image(cv::Rect(0, 8, kW, kH - 16))));
  EXPECT_GT(g->meta.source_frame_id, id_before);
  EXPECT_GT(g->meta.sequence, seq_before);
  src->stop();
}

TEST(AravisGige, CameraAbsentAtStartIsRetriedNotFatal) {
  CameraConfig cfg = gige_config();
  cfg.reconnect_backoff_max_ms = 500;
  auto src = make_aravis_source(cfg);
  ASSERT_NO_THROW(src->start());
  EXPECT_FALSE(src->stats().connected);
  EXPECT_FALSE(src->next(200ms).has_value());

  auto cam_owner = open_fake_camera(fake_options(), rendered().image);
  fake_gige::FakeGigeCamera& cam = *cam_owner;
  auto f = next_frame(*src, 15000ms);
  ASSERT_TRUE(f) << src->stats().last_error;
  EXPECT_EQ(f->meta.status, FrameStatus::ok);
  EXPECT_TRUE(src->stats().connected);
  EXPECT_EQ(src->stats().reconnects, 0u) << "the first connection is not a reconnect";
  EXPECT_EQ(cam.registers().exposure_us, 5000u);
  src->stop();  // while the camera is still there: stopping a vanished one waits out GVCP retries
}

TEST(AravisGige, OpensByBareSerialNumberThroughDiscovery) {
  auto cam_owner = open_fake_camera(fake_options(), rendered().image);
  CameraConfig cfg = gige_config();
  cfg.aravis.device = "SPHERED-TEST";  // Aravis itself only matches vendor-model-serial ids
  auto src = make_aravis_source(cfg);
  src->start();
  ASSERT_TRUE(src->stats().connected) << src->stats().last_error;
  auto f = next_frame(*src, 3000ms);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->meta.status, FrameStatus::ok);
  EXPECT_NE(src->describe().find("SPHERED-TEST"), std::string::npos) << src->describe();
}

TEST(AravisGige, ReopenRestartsTheStreamAndKeepsIdsIncreasing) {
  auto cam_owner = open_fake_camera(fake_options(), rendered().image);
  auto src = make_aravis_source(gige_config());
  src->start();
  auto f = next_frame(*src, 3000ms);
  ASSERT_TRUE(f);
  const std::uint64_t id = f->meta.source_frame_id, seq = f->meta.sequence;
  src->reopen();  // what the runtime does after camera.reopen_after_ms without frames
  EXPECT_TRUE(src->stats().connected) << src->stats().last_error;
  EXPECT_EQ(src->stats().reconnects, 1u);
  auto g = next_frame(*src, 3000ms);
  ASSERT_TRUE(g);
  EXPECT_GT(g->meta.source_frame_id, id);
  EXPECT_EQ(g->meta.sequence, seq + 1);
  // The frame from before the reopen is still intact (its stream is gone).
  if (f->meta.status == FrameStatus::ok) {
    EXPECT_TRUE(same_pixels(f->image, rendered().image));
  }
}
