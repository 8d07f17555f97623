#pragma once
// camera.backend: sim — the simulator renderer as a live camera.
//
// Frame n shows the scene at nominal time t = n / camera.fps (motion is a
// function of the sequence, not of the wall clock), rendered with noise seed
// camera.sim.seed mixed with n: every run of a config yields the same frames.
// Frames are rendered on the capture thread inside next(), paced with
// CLOCK_MONOTONIC; when rendering takes longer than a period the source counts
// a "render_overrun" error and restarts its schedule (it never bursts).
//
// Ground truth of every delivered frame is logged at debug level, kept in
// memory for the last kTruthKept frames (truth_for) and, with
// camera.sim.truth_jsonl, appended to a JSON Lines file:
//   {"seq":N,"t_realtime_ns":..,"t_monotonic_ns":..,"spheres":[{"center_mm":[x,y,z],
//    "radius_mm":r,"projected_center_px":[u,v],"fully_visible":true}]}
// Truth is for checking only; nothing in the measurement path reads it.
//
// Threading: the FrameSource rules (capture thread); truth_for() and stats()
// from any thread.
#include <cstdio>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "capture/pacer.hpp"
#include "capture/camera_config.hpp"
#include "sphered/capture/frame_source.hpp"

namespace sphered::capture {

class SimSource final : public FrameSource {
 public:
  static constexpr std::size_t kTruthKept = 256;

  explicit SimSource(const CameraConfig& cfg);
  ~SimSource() override;

  std::string describe() const override;
  void start() override;
  std::optional<Frame> next(std::chrono::milliseconds timeout) override;
  void reopen() override;
  void stop() override;
  SourceStats stats() const override;

  // The scene frame `sequence` shows (pure; any thread).
  sim::SceneSpec scene_for(std::uint64_t sequence) const;
  std::optional<std::vector<sim::SphereTruth>> truth_for(std::uint64_t sequence) const;

 private:
  CameraConfig cfg_;
  FramePacer pacer_;
  bool started_ = false;
  std::uint64_t seq_ = 0;
  std::FILE* truth_file_ = nullptr;
  mutable std::mutex mu_;  // guards stats_ and truth_
  SourceStats stats_;
  std::deque<std::pair<std::uint64_t, std::vector<sim::SphereTruth>>> truth_;
};

// Sphere centres at nominal time t_s under cfg.motion (pure; tests use it).
std::vector<cv::Vec3d> sim_centres_at(const SimConfig& cfg, double t_s);

}  // namespace sphered::capture
