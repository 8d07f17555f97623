#include "capture/sim/sim_source.hpp"
#include "capture/frame_source_factory.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <numbers>

#include <spdlog/spdlog.h>

#include "sphered/error.hpp"

namespace sphered::capture {

namespace {

// Triangle wave of amplitude `a`: 0 at s = 0, rising with slope 1 (bounce between -a and +a).
double bounce(double s, double a) {
  if (a <= 0) return s;
  const double period = 4 * a;
  double p = std::fmod(s + a, period);
  if (p < 0) p += period;
  return p < 2 * a ? p - a : 3 * a - p;
}

std::uint64_t frame_seed(std::uint64_t base, std::uint64_t seq) {
  // splitmix64 of (base, seq): neighbouring frames get unrelated noise.
  std::uint64_t z = base + 0x9E3779B97F4A7C15ull * (seq + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::string truth_json(const FrameMetadata& m, const std::vector<sim::SphereTruth>& truth) {
  std::string s = fmt::format("{{\"seq\":{},\"t_realtime_ns\":{},\"t_monotonic_ns\":{},\"spheres\":[", m.sequence,
                              m.t_realtime_ns, m.t_monotonic_ns);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const auto& t = truth[i];
    s += fmt::format(
        "{}{{\"center_mm\":[{:.6f},{:.6f},{:.6f}],\"radius_mm\":{:.6f},\"projected_center_px\":[{:.6f},{:.6f}],"
        "\"fully_visible\":{}}}",
        i ? "," : "", t.center_mm[0], t.center_mm[1], t.center_mm[2], t.radius_mm, t.projected_center_px.x,
        t.projected_center_px.y, t.fully_visible ? "true" : "false");
  }
  s += "]}";
  return s;
}

}  // namespace

std::vector<cv::Vec3d> sim_centres_at(const SimConfig& cfg, double t_s) {
  std::vector<cv::Vec3d> out;
  out.reserve(cfg.scene.spheres.size());
  const SimMotion& m = cfg.motion;
  cv::Vec3d offset(0, 0, 0);
  if (m.kind == MotionKind::linear) {
    const double speed = cv::norm(m.velocity_mm_s);
    if (speed > 0) offset = m.velocity_mm_s * (bounce(speed * t_s, m.travel_mm) / speed);
  } else if (m.kind == MotionKind::circular) {
    // The path passes through the configured centre at t = 0 (so the scene
    // starts where the config puts it); the circle's centre lies radius_mm
    // towards -x of it and the angle grows from +x towards +y (image down).
    const double a = 2 * std::numbers::pi * t_s / m.period_s;
    offset = cv::Vec3d(m.radius_mm * (std::cos(a) - 1), m.radius_mm * std::sin(a), 0);
  }
  for (const auto& sp : cfg.scene.spheres) out.push_back(sp.center_mm + offset);
  return out;
}

SimSource::SimSource(const CameraConfig& cfg) : cfg_(cfg), pacer_(cfg.fps) {
  for (const auto& sp : cfg_.sim.scene.spheres)
    if (!(sp.radius_mm > 0))
      throw StartupError("sim: a sphere has no radius (camera.sim.radius_mm / sphere.radius_mm not resolved)");
}

SimSource::~SimSource() { stop(); }

std::string SimSource::describe() const {
  return fmt::format("sim {}x{} {} sphere(s) {} motion @ {} fps", cfg_.sim.scene.size.width, cfg_.sim.scene.size.height,
                     cfg_.sim.scene.spheres.size(), enum_name(kMotionKindNames, cfg_.sim.motion.kind), cfg_.fps);
}

void SimSource::start() {
  if (started_) return;
  if (!cfg_.sim.truth_jsonl.empty()) {
    truth_file_ = std::fopen(cfg_.sim.truth_jsonl.c_str(), "w");
    if (!truth_file_)
      throw StartupError("camera.sim.truth_jsonl: cannot open '" + cfg_.sim.truth_jsonl + "': " + std::strerror(errno));
  }
  started_ = true;
  pacer_.reset();
  std::lock_guard lk(mu_);
  stats_.connected = true;
}

sim::SceneSpec SimSource::scene_for(std::uint64_t sequence) const {
  sim::SceneSpec scene = cfg_.sim.scene;
  const auto centres = sim_centres_at(cfg_.sim, static_cast<double>(sequence) / cfg_.fps);
  for (std::size_t i = 0; i < centres.size(); ++i) scene.spheres[i].center_mm = centres[i];
  scene.noise.seed = frame_seed(cfg_.sim.scene.noise.seed, sequence);
  return scene;
}

std::optional<Frame> SimSource::next(std::chrono::milliseconds timeout) {
  if (!started_) return std::nullopt;
  if (!pacer_.wait_due(timeout)) {
    std::lock_guard lk(mu_);
    ++stats_.timeouts;
    return std::nullopt;
  }
  const std::uint64_t seq = seq_++;
  sim::RenderedFrame r = sim::render_spheres(scene_for(seq));
  Frame f;
  f.image = std::move(r.image);
  f.meta.sequence = seq;
  f.meta.source_frame_id = seq;
  f.meta.t_realtime_ns = now_realtime_ns();
  f.meta.t_monotonic_ns = now_monotonic_ns();
  const bool overrun = pacer_.advance();

  if (spdlog::should_log(spdlog::level::debug)) {
    std::string centres;
    for (const auto& t : r.truth)
      centres += fmt::format(" ({:.4f}, {:.4f}, {:.4f})", t.center_mm[0], t.center_mm[1], t.center_mm[2]);
    spdlog::debug("sim: frame {} truth centres mm:{}", seq, centres.empty() ? " none" : centres);
  }
  if (truth_file_) {
    const std::string line = truth_json(f.meta, r.truth);
    std::fputs(line.c_str(), truth_file_);
    std::fputc('\n', truth_file_);
    std::fflush(truth_file_);
  }
  std::lock_guard lk(mu_);
  ++stats_.frames;
  if (overrun) {
    const auto n = ++stats_.errors["render_overrun"];
    stats_.last_error = fmt::format("rendering is slower than the {} fps period", cfg_.fps);
    // Say so, but not for every frame of a scene that is simply too big.
    if ((n & (n - 1)) == 0) spdlog::warn("sim: {} ({} overruns so far)", stats_.last_error, n);
  }
  truth_.emplace_back(seq, std::move(r.truth));
  while (truth_.size() > kTruthKept) truth_.pop_front();
  return f;
}

void SimSource::reopen() {
  spdlog::info("sim: reopen (schedule restarted)");
  pacer_.reset();
}

void SimSource::stop() {
  started_ = false;
  if (truth_file_) {
    std::fclose(truth_file_);
    truth_file_ = nullptr;
  }
  std::lock_guard lk(mu_);
  stats_.connected = false;
}

SourceStats SimSource::stats() const {
  std::lock_guard lk(mu_);
  return stats_;
}

std::optional<std::vector<sim::SphereTruth>> SimSource::truth_for(std::uint64_t sequence) const {
  std::lock_guard lk(mu_);
  for (const auto& [s, t] : truth_)
    if (s == sequence) return t;
  return std::nullopt;
}

}  // namespace sphered::capture

namespace sphered {
std::unique_ptr<FrameSource> make_sim_source(const CameraConfig& cfg) {
  return std::make_unique<capture::SimSource>(cfg);
}
}  // namespace sphered
