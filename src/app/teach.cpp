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

}  // namespace

int run_teach_target(const Config& cfg, const TeachOptions& opts) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(opts.dir, ec)) throw StartupError("--replay: '" + opts.dir + "' is not a readable directory");
  std::string list_error;
  const auto listed = list_image_files(opts.dir, kFrameImageExtensions, &list_error);
  if (!listed) throw StartupError("--replay: " + list_error);

  PipelineParams params = cfg.pipeline;
  params.targets.clear();  // the geometry being taught may not match any configured one
  Pipeline pipeline(cfg.calibration, params);
  std::vector<int> ids;  // the first usable frame's valid spheres
  std::vector<Points> frames;
  std::size_t skipped = 0;
  for (std::size_t i = 0; i < listed->size(); ++i) {
    Frame f;
    f.meta.sequence = i;
    f.meta.name = (*listed)[i].filename().string();
    // The daemon's decoder (header-checked, size-bounded), as --replay.
    ImageLimits limits;
    limits.exact = cfg.calibration.image_size;
    DecodedImage d = decode_image_file((*listed)[i], limits);
    if (d.ok()) {
      f.image = std::move(d.image);
    } else {
      f.meta.status = FrameStatus::corrupt;
      f.meta.error = d.error;
    }
    const Measurement m = pipeline.measure(f);
    std::vector<int> v;
    std::map<int, cv::Vec3d> pos;
    for (const auto& s : m.spheres)
      if (s.valid) v.push_back(s.id), pos[s.id] = s.position_mm;
    if (ids.empty() && v.size() >= 3) ids = v;
    if (v.size() < 3 || v != ids) {
      ++skipped;
      spdlog::info("teach: {}: {} valid spheres, not the first usable frame's {}: skipped", f.meta.name, v.size(),
                   ids.size());
      continue;
    }
    Points P(3, static_cast<Eigen::Index>(ids.size()));
    for (std::size_t k = 0; k < ids.size(); ++k)
      for (int r = 0; r < 3; ++r) P(r, static_cast<Eigen::Index>(k)) = pos[ids[k]][r];
    frames.push_back(P);
  }
  if (frames.size() < 2)
    throw StartupError("--teach-target: " + std::to_string(frames.size()) + " usable frame(s) in '" + opts.dir +
                       "' (need >= 2 frames with the same >= 3 valid spheres; " + std::to_string(skipped) +
                       " skipped)");
  // Align every frame onto the first, average, align onto the average once
  // more (so the reference frame's own noise does not stay in the result).
  const auto n = frames[0].cols();
  Points mean = frames[0];
  for (int pass = 0; pass < 2; ++pass) {
    Points sum = Points::Zero(3, n);
    for (const Points& P : frames) {
      const Eigen::Matrix4d T = Eigen::umeyama(P, mean, false);
      sum += (T.topLeftCorner<3, 3>() * P).colwise() + Eigen::Vector3d(T.topRightCorner<3, 1>());
    }
    mean = sum / static_cast<double>(frames.size());
  }
  // Scatter of the aligned frames about the mean, per sphere.
  std::vector<double> sd(static_cast<std::size_t>(n), 0);
  for (const Points& P : frames) {
    const Eigen::Matrix4d T = Eigen::umeyama(P, mean, false);
    const Points A = (T.topLeftCorner<3, 3>() * P).colwise() + Eigen::Vector3d(T.topRightCorner<3, 1>());
    for (Eigen::Index k = 0; k < n; ++k) sd[static_cast<std::size_t>(k)] += (A.col(k) - mean.col(k)).squaredNorm();
  }
  const double N = static_cast<double>(frames.size());
  double worst_mean_sigma = 0;
  for (double& s : sd) {
    s = std::sqrt(s / (3 * std::max(1.0, N - 1)));  // 1 sigma per axis of one frame
    worst_mean_sigma = std::max(worst_mean_sigma, s / std::sqrt(N));
  }
  const Points G = to_target_frame(mean);

  TargetSpec spec;
  spec.name = opts.name;
  for (Eigen::Index k = 0; k < n; ++k) spec.spheres_mm.emplace_back(G(0, k), G(1, k), G(2, k));
  // The nominal's own uncertainty: the mean's 1 sigma, at least 1 um.
  spec.geometry_sigma_mm = std::max(0.001, worst_mean_sigma);
  std::string key;
  if (std::string why = check_targets({spec}, &key); !why.empty())
    throw StartupError("--teach-target: the taught geometry cannot be used: " + why);

  std::ostringstream o;
  o << "# taught by sphered --teach-target from " << frames.size() << " frames of " << opts.dir << " (" << skipped
    << " skipped)\n"
    << "# target coordinates: origin at sphere 0, x toward sphere 1, z normal to spheres 0-1-2\n"
    << "# per sphere: 1 sigma per axis of one frame about the mean / of the mean (mm)\n";
  for (Eigen::Index k = 0; k < n; ++k)
    o << "#   sphere " << k << " (id " << ids[static_cast<std::size_t>(k)]
      << "): " << num(sd[static_cast<std::size_t>(k)], 4) << " / "
      << num(sd[static_cast<std::size_t>(k)] / std::sqrt(N), 4) << "\n";
  o << "# inter-sphere distances (mm):";
  for (Eigen::Index a = 0; a < n; ++a)
    for (Eigen::Index b = a + 1; b < n; ++b) o << " " << a << "-" << b << " " << num((G.col(a) - G.col(b)).norm(), 4);
  o << "\ntargets:\n  - name: " << opts.name << "\n    spheres: [";
  for (Eigen::Index k = 0; k < n; ++k)
    o << (k ? ", " : "") << "[" << num(G(0, k), 4) << ", " << num(G(1, k), 4) << ", " << num(G(2, k), 4) << "]";
  o << "]\n    geometry_sigma_mm: " << num(spec.geometry_sigma_mm, 4) << "\n";

  if (!opts.output.empty() && opts.output != "-") {
    std::ofstream f(opts.output, std::ios::out | std::ios::trunc);
    if (!f) throw StartupError("--output: cannot open '" + opts.output + "' for writing");
    f << o.str();
    if (!f.flush()) throw StartupError("--output: write failed");
  } else {
    std::cout << o.str() << std::flush;
  }
  spdlog::info("teach: target '{}' from {} frames ({} skipped), {} spheres, worst 1 sigma of the mean {:.4f} mm",
               opts.name, frames.size(), skipped, n, worst_mean_sigma);
  return 0;
}

}  // namespace sphered
