#include "app/teach.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <spdlog/spdlog.h>

#include "sphered/error.hpp"
#include "io/image_decode.hpp"
#include "io/image_files.hpp"
#include "measure/pipeline.hpp"
#include "targets/target_spec.hpp"

namespace sphered {

namespace {

using Points = Eigen::Matrix3Xd;

std::string num(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// Target coordinates from camera-frame points: origin at sphere 0, x toward
// sphere 1, z along (p1 - p0) x (p2 - p0). A fixed rule, so teaching the same
// target twice gives comparable numbers.
Points to_target_frame(const Points& P) {
  const Eigen::Vector3d o = P.col(0);
  const Eigen::Vector3d x = (P.col(1) - o).normalized();
  const Eigen::Vector3d z = x.cross(P.col(2) - o).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R;
  R.row(0) = x.transpose();
  R.row(1) = y.transpose();
  R.row(2) = z.transpose();
  return R * (P.colwise() - o);
}

// The frame files, refused up front with the reason, so a typo in the folder
// is a clear start-up error rather than "0 usable frames".
std::vector<std::filesystem::path> frame_files(const TeachOptions& opts) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(opts.dir, ec)) throw StartupError("--replay: '" + opts.dir + "' is not a readable directory");
  std::string list_error;
  const auto listed = list_image_files(opts.dir, kFrameImageExtensions, &list_error);
  if (!listed) throw StartupError("--replay: " + list_error);
  return *listed;
}

// Frame i as --replay reads it, with the daemon's decoder (header-checked,
// size-bounded): a file that does not decode becomes a corrupt frame, which
// the pipeline reports like any other and the teach then skips.
Frame read_frame(const Config& cfg, const std::filesystem::path& file, std::size_t i) {
  Frame f;
  f.meta.sequence = i;
  f.meta.name = file.filename().string();
  ImageLimits limits;
  limits.exact = cfg.calibration.image_size;
  DecodedImage d = decode_image_file(file, limits);
  if (d.ok()) {
    f.image = std::move(d.image);
  } else {
    f.meta.status = FrameStatus::corrupt;
    f.meta.error = d.error;
  }
  return f;
}

// The usable frames: the ones whose valid spheres are exactly those of the
// first frame with >= 3 (same ids, so column k is the same physical sphere in
// every frame), as 3 x n point sets in that id order.
struct TaughtFrames {
  std::vector<int> ids;  // the first usable frame's valid spheres
  std::vector<Points> frames;
  std::size_t skipped = 0;
};

TaughtFrames collect_frames(const Config& cfg, const std::vector<std::filesystem::path>& files) {
  PipelineParams params = cfg.pipeline;
  params.targets.clear();  // the geometry being taught may not match any configured one
  Pipeline pipeline(cfg.calibration, params);
  TaughtFrames t;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const Frame f = read_frame(cfg, files[i], i);
    const Measurement m = pipeline.measure(f);
    std::vector<int> v;
    std::map<int, cv::Vec3d> pos;
    for (const auto& s : m.spheres)
      if (s.valid) v.push_back(s.id), pos[s.id] = s.position_mm;
    if (t.ids.empty() && v.size() >= 3) t.ids = v;
    if (v.size() < 3 || v != t.ids) {
      ++t.skipped;
      spdlog::info("teach: {}: {} valid spheres, not the first usable frame's {}: skipped", f.meta.name, v.size(),
                   t.ids.size());
      continue;
    }
    Points P(3, static_cast<Eigen::Index>(t.ids.size()));
    for (std::size_t k = 0; k < t.ids.size(); ++k)
      for (int r = 0; r < 3; ++r) P(r, static_cast<Eigen::Index>(k)) = pos[t.ids[k]][r];
    t.frames.push_back(P);
  }
  return t;
}

// P moved rigidly onto `onto` (least squares, no scale: a target does not
// change size between frames).
Points aligned(const Points& P, const Points& onto) {
  const Eigen::Matrix4d T = Eigen::umeyama(P, onto, false);
  return (T.topLeftCorner<3, 3>() * P).colwise() + Eigen::Vector3d(T.topRightCorner<3, 1>());
}

// Align every frame onto the first, average, align onto the average once
// more (so the reference frame's own noise does not stay in the result).
Points mean_shape(const std::vector<Points>& frames) {
  const auto n = frames[0].cols();
  Points mean = frames[0];
  for (int pass = 0; pass < 2; ++pass) {
    Points sum = Points::Zero(3, n);
    for (const Points& P : frames) sum += aligned(P, mean);
    mean = sum / static_cast<double>(frames.size());
  }
  return mean;
}

// How well the frames agree, per sphere: the scatter of the aligned frames
// about the mean, 1 sigma per axis of one frame. It is what tells a good
// teach from a bad one, and its worst value / sqrt(frames) becomes the
// nominal's own uncertainty.
std::vector<double> per_sphere_sigma(const std::vector<Points>& frames, const Points& mean) {
  const auto n = mean.cols();
  std::vector<double> sd(static_cast<std::size_t>(n), 0);
  for (const Points& P : frames) {
    const Points A = aligned(P, mean);
    for (Eigen::Index k = 0; k < n; ++k) sd[static_cast<std::size_t>(k)] += (A.col(k) - mean.col(k)).squaredNorm();
  }
  const double N = static_cast<double>(frames.size());
  for (double& s : sd) s = std::sqrt(s / (3 * std::max(1.0, N - 1)));
  return sd;
}

// The targets: entry with the evidence a reviewer needs as comments above
// it (frames used, the coordinate rule, per-sphere scatter, distances), so the
// file explains itself when it is pasted into a configuration.
std::string target_yaml(const TargetSpec& spec, const Points& G, const TaughtFrames& t, const std::vector<double>& sd,
                        const std::string& dir) {
  const auto n = G.cols();
  const double N = static_cast<double>(t.frames.size());
  std::ostringstream o;
  o << "# taught by sphered --teach-target from " << t.frames.size() << " frames of " << dir << " (" << t.skipped
    << " skipped)\n"
    << "# target coordinates: origin at sphere 0, x toward sphere 1, z normal to spheres 0-1-2\n"
    << "# per sphere: 1 sigma per axis of one frame about the mean / of the mean (mm)\n";
  for (Eigen::Index k = 0; k < n; ++k)
    o << "#   sphere " << k << " (id " << t.ids[static_cast<std::size_t>(k)]
      << "): " << num(sd[static_cast<std::size_t>(k)], 4) << " / "
      << num(sd[static_cast<std::size_t>(k)] / std::sqrt(N), 4) << "\n";
  o << "# inter-sphere distances (mm):";
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = a + 1; b < n; ++b) o << " " << a << "-" << b << " " << num((G.col(a) - G.col(b)).norm(), 4);
  o << "\ntargets:\n  - name: " << spec.name << "\n    spheres: [";
  for (Eigen::Index k = 0; k < n; ++k)
    o << (k ? ", " : "") << "[" << num(G(0, k), 4) << ", " << num(G(1, k), 4) << ", " << num(G(2, k), 4) << "]";
  o << "]\n    geometry_sigma_mm: " << num(spec.geometry_sigma_mm, 4) << "\n";
  return o.str();
}

// --output FILE, or stdout for "-" / none; a failed write is an error, not a
// silently truncated entry.
void write_output(const TeachOptions& opts, const std::string& text) {
  if (!opts.output.empty() && opts.output != "-") {
    std::ofstream f(opts.output, std::ios::out | std::ios::trunc);
    if (!f) throw StartupError("--output: cannot open '" + opts.output + "' for writing");
    f << text;
    if (!f.flush()) throw StartupError("--output: write failed");
  } else {
    std::cout << text << std::flush;
  }
}

}  // namespace

int run_teach_target(const Config& cfg, const TeachOptions& opts) {
  const TaughtFrames t = collect_frames(cfg, frame_files(opts));
  if (t.frames.size() < 2)
    throw StartupError("--teach-target: " + std::to_string(t.frames.size()) + " usable frame(s) in '" + opts.dir +
                       "' (need >= 2 frames with the same >= 3 valid spheres; " + std::to_string(t.skipped) +
                       " skipped)");
  const Points mean = mean_shape(t.frames);
  const std::vector<double> sd = per_sphere_sigma(t.frames, mean);
  const double N = static_cast<double>(t.frames.size());
  double worst_mean_sigma = 0;
  for (const double s : sd) worst_mean_sigma = std::max(worst_mean_sigma, s / std::sqrt(N));
  const Points G = to_target_frame(mean);

  TargetSpec spec;
  spec.name = opts.name;
  for (Eigen::Index k = 0; k < G.cols(); ++k) spec.spheres_mm.emplace_back(G(0, k), G(1, k), G(2, k));
  // The nominal's own uncertainty: the mean's 1 sigma, at least 1 um.
  spec.geometry_sigma_mm = std::max(0.001, worst_mean_sigma);
  std::string key;
  if (std::string why = check_targets({spec}, &key); !why.empty())
    throw StartupError("--teach-target: the taught geometry cannot be used: " + why);

  write_output(opts, target_yaml(spec, G, t, sd, opts.dir));
  spdlog::info("teach: target '{}' from {} frames ({} skipped), {} spheres, worst 1 sigma of the mean {:.4f} mm",
               opts.name, t.frames.size(), t.skipped, G.cols(), worst_mean_sigma);
  return 0;
}

}  // namespace sphered
