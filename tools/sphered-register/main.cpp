// sphered-register: camera -> robot base registration from one sphere on the
// robot flange (issue #12; the workflow: docs/registration.md).
// Results go to stdout, problems to stderr.
// Exit codes: 0 ok, 2 bad arguments or bad input (pose file, measurements,
// mismatched counts, too few or degenerate poses), 1 unexpected failure.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/config.hpp"
#include "io/image_decode.hpp"
#include "io/image_files.hpp"
#include "measure/pipeline.hpp"
#include "registration/registration_config.hpp"
#include "registration/robot_pose.hpp"
#include "registration/solver.hpp"
#include "sphered/version.hpp"

namespace reg = sphered::registration;

namespace {

constexpr const char* kUsage =
    R"(usage: sphered-register --poses FILE (--measurements FILE | --frames DIR --config FILE) [options]

Solves the camera -> robot base transform and the sphere's offset on the
flange from N robot poses and the sphere measured at each, prints the
residual of every pose, the outlier poses, the transform and its
uncertainty, and writes a `registration:` block for sphered.yaml.

input:
  --poses FILE            flange poses: a line 'convention: kuka|abb|fanuc|ur', a CSV
                          header (frame, then the convention's columns) and one pose a
                          line (docs/registration.md, "The pose file")
  --measurements FILE     the JSON Lines `sphered --replay DIR` wrote for the matching
                          frames (one frame a line; matched by frame name when the pose
                          file has a frame column, else by order)
  --frames DIR            or: measure the frames in DIR here, with the pipeline of
  --config FILE           this sphered configuration (calibration, sphere.radius_mm, ...)

options:
  --output FILE           write the registration: block (YAML) to FILE
  --robot-sigma-mm S      the robot's position error, 1 sigma per axis (default 0.05)
  --robot-sigma-deg S     the robot's orientation error, 1 sigma per axis (default 0.01)
  --camera-sigma-mm S     1 sigma per axis of a sphere centre when the measurements carry
                          none (JSON Lines without sigma_mm)
  --sphere-id N           use sphere N of each frame (default: the one valid sphere)
  --outlier-sigma K       a pose whose normalised residual exceeds K is an outlier (default 4)
  -h, --help              this text
  --version               print the version

exit codes: 0 ok, 2 bad arguments or bad input (unknown convention, malformed
pose file or measurements, mismatched counts, too few or degenerate poses),
1 unexpected failure.
)";

struct Args {
  std::string poses, measurements, frames, config, output;
  double robot_mm = 0.05, robot_deg = 0.01, camera_mm = -1, outlier_sigma = 4;
  int sphere_id = -1;
};

double to_number(const std::string& flag, const std::string& v, double min, double max) {
  std::size_t n = 0;
  double d = 0;
  try {
    d = std::stod(v, &n);
  } catch (const std::exception&) {
    n = 0;
  }
  if (v.empty() || n != v.size() || !std::isfinite(d) || d < min || d > max)
    throw reg::InputError(flag + " '" + v + "': must be a number in [" + std::to_string(min) + ", " +
                          std::to_string(max) + "]");
  return d;
}

bool parse_args(int argc, char** argv, Args& a) {
  std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& f = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw reg::InputError(f + " needs a value (see --help)");
      return args[++i];
    };
    if (f == "-h" || f == "--help") {
      std::cout << kUsage;
      return false;
    } else if (f == "--version") {
      std::cout << "sphered-register " << sphered::kVersion << "\n";
      return false;
    } else if (f == "--poses")
      a.poses = value();
    else if (f == "--measurements")
      a.measurements = value();
    else if (f == "--frames")
      a.frames = value();
    else if (f == "--config")
      a.config = value();
    else if (f == "--output")
      a.output = value();
    else if (f == "--robot-sigma-mm")
      a.robot_mm = to_number(f, value(), 0, 100);
    else if (f == "--robot-sigma-deg")
      a.robot_deg = to_number(f, value(), 0, 10);
    else if (f == "--camera-sigma-mm")
      a.camera_mm = to_number(f, value(), 1e-6, 100);
    else if (f == "--sphere-id")
      a.sphere_id = static_cast<int>(to_number(f, value(), 0, 63));
    else if (f == "--outlier-sigma")
      a.outlier_sigma = to_number(f, value(), 2, 100);
    else
      throw reg::InputError("unknown argument '" + f + "' (see --help)");
  }
  if (a.poses.empty()) throw reg::InputError("--poses FILE is required (see --help)");
  if (a.measurements.empty() == a.frames.empty())
    throw reg::InputError("give exactly one of --measurements FILE or --frames DIR (see --help)");
  if (!a.frames.empty() && a.config.empty())
    throw reg::InputError("--frames DIR needs --config FILE (the pipeline to measure with)");
  return true;
}

// One frame's sphere, as the tool uses it.
struct Measured {
  std::string frame;
  std::string where;  // "FILE:LINE" or the image path, for messages
  std::optional<Eigen::Vector3d> position_mm;
  std::optional<Eigen::Vector3d> sigma_mm;
  std::string why_not;  // no usable sphere: why
};

// Picks the sphere of a frame: --sphere-id, or the one valid sphere.
template <class Sphere, class Get>
void pick(Measured& m, const std::vector<Sphere>& spheres, int want_id, Get&& get) {
  int valid = 0;
  for (const auto& s : spheres) {
    const auto [id, ok] = get.id_valid(s);
    if (want_id >= 0 && id != want_id) continue;
    if (!ok) {
      if (want_id >= 0) m.why_not = "sphere " + std::to_string(want_id) + " is not valid";
      continue;
    }
    ++valid;
    get.fill(s, m);
  }
  if (valid == 0 && m.why_not.empty())
    m.why_not = want_id >= 0 ? "no sphere " + std::to_string(want_id) : "no valid sphere";
  if (valid > 1) {
    m.position_mm.reset();
    m.why_not = std::to_string(valid) + " valid spheres: say which with --sphere-id";
  }
}

std::vector<Measured> read_measurements(const std::string& path, int want_id) {
  std::ifstream in(path);
  if (!in) throw reg::InputError(path + ": cannot read the measurements");
  std::vector<Measured> out;
  std::string line;
  int n = 0;
  using nlohmann::json;
  struct Get {
    std::pair<int, bool> id_valid(const json& s) const {
      return {s.value("id", -1), s.value("valid", false) && s.contains("position_mm")};
    }
    void fill(const json& s, Measured& m) const {
      const auto& p = s.at("position_mm");
      m.position_mm = Eigen::Vector3d(p.at("x").get<double>(), p.at("y").get<double>(), p.at("z").get<double>());
      if (s.contains("sigma_mm") && s["sigma_mm"].is_object()) {
        const auto& q = s["sigma_mm"];
        if (q.at("x").is_number() && q.at("y").is_number() && q.at("z").is_number())
          m.sigma_mm = Eigen::Vector3d(q["x"].get<double>(), q["y"].get<double>(), q["z"].get<double>());
      }
    }
  };
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    Measured m;
    m.where = path + ":" + std::to_string(n);
    try {
      const json j = json::parse(line);
      m.frame = j.value("frame", "");
      if (j.value("status", "") == "error")
        m.why_not = "frame error: " + j.value("error", "");
      else
        pick(m, j.value("spheres", json::array()).get<std::vector<json>>(), want_id, Get{});
    } catch (const json::exception& e) {
      throw reg::InputError(m.where + ": not a sphered JSON Lines record: " + e.what());
    }
    out.push_back(std::move(m));
  }
  if (out.empty()) throw reg::InputError(path + ": no measurements (empty file)");
  return out;
}

std::vector<Measured> measure_frames(const std::string& dir, const std::string& config, int want_id) {
  const sphered::Config cfg = sphered::load_config(config);
  std::string err;
  const auto files = sphered::list_image_files(dir, sphered::kFrameImageExtensions, &err);
  if (!files) throw reg::InputError("--frames: " + err);
  if (files->empty()) throw reg::InputError("--frames: no image files in '" + dir + "'");
  sphered::Pipeline pipeline(cfg.calibration, cfg.pipeline);
  std::vector<Measured> out;
  struct Get {
    std::pair<int, bool> id_valid(const sphered::SphereResult& s) const { return {s.id, s.valid}; }
    void fill(const sphered::SphereResult& s, Measured& m) const {
      m.position_mm = Eigen::Vector3d(s.position_mm[0], s.position_mm[1], s.position_mm[2]);
      m.sigma_mm = Eigen::Vector3d(s.sigma_mm[0], s.sigma_mm[1], s.sigma_mm[2]);
    }
  };
  for (std::size_t i = 0; i < files->size(); ++i) {
    sphered::Frame f;
    f.meta.sequence = i;
    f.meta.name = (*files)[i].filename().string();
    // The daemon's decoder (header-checked, size-bounded; docs/architecture.md).
    sphered::ImageLimits limits;
    limits.exact = cfg.calibration.image_size;
    sphered::DecodedImage d = sphered::decode_image_file((*files)[i], limits);
    if (d.ok()) {
      f.image = std::move(d.image);
    } else {
      f.meta.status = sphered::FrameStatus::corrupt;
      f.meta.error = d.error;
    }
    // Each pose is a separate scene: no tracking state carried between frames.
    pipeline.reset_tracking();
    const sphered::Measurement meas = pipeline.measure(f);
    Measured m;
    m.frame = f.meta.name;
    m.where = (*files)[i].string();
    if (meas.status == sphered::MeasureStatus::error)
      m.why_not = "frame error: " + meas.error;
    else
      pick(m, meas.spheres, want_id, Get{});
    out.push_back(std::move(m));
  }
  return out;
}

std::string f3(const Eigen::Vector3d& v, int prec) {
  char b[160];
  std::snprintf(b, sizeof b, "%*.*f %*.*f %*.*f", prec + 6, prec, v.x(), prec + 6, prec, v.y(), prec + 6, prec, v.z());
  return b;
}

int run(const Args& a) {
  const reg::PoseFile poses = reg::read_pose_csv(a.poses);
  const std::vector<Measured> meas = a.measurements.empty() ? measure_frames(a.frames, a.config, a.sphere_id)
                                                            : read_measurements(a.measurements, a.sphere_id);
  const std::string src = a.measurements.empty() ? a.frames : a.measurements;
  if (poses.rows.empty()) throw reg::InputError(a.poses + ": no poses");
  const bool by_name = !poses.rows.front().frame.empty();
  if (poses.rows.size() != meas.size())
    throw reg::InputError("mismatched counts: " + std::to_string(poses.rows.size()) + " poses in " + a.poses + " but " +
                          std::to_string(meas.size()) + " measured frames in " + src +
                          ": every pose needs exactly one frame and every frame one pose");
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < meas.size(); ++i) {
    if (by_name && !index.emplace(meas[i].frame, i).second)
      throw reg::InputError(meas[i].where + ": frame '" + meas[i].frame + "' appears twice in " + src);
  }
  std::vector<reg::Observation> obs;
  std::vector<std::string> left_out;
  for (std::size_t i = 0; i < poses.rows.size(); ++i) {
    const reg::PoseRow& row = poses.rows[i];
    std::size_t k = i;
    if (by_name) {
      const auto it = index.find(row.frame);
      if (it == index.end())
        throw reg::InputError(a.poses + ":" + std::to_string(row.line) + ": frame '" + row.frame +
                              "' is not among the measured frames of " + src);
      k = it->second;
    }
    const Measured& m = meas[k];
    const std::string label =
        by_name ? row.frame : "pose " + std::to_string(i) + " (line " + std::to_string(row.line) + ")";
    if (!m.position_mm) {
      left_out.push_back(label + ": " + m.why_not);
      continue;
    }
    Eigen::Vector3d sig;
    if (m.sigma_mm && m.sigma_mm->allFinite())
      sig = *m.sigma_mm;
    else if (a.camera_mm > 0)
      sig = Eigen::Vector3d::Constant(a.camera_mm);
    else
      throw reg::InputError(m.where +
                            ": the measurement has no sigma_mm: give --camera-sigma-mm S (the sphere "
                            "centre's 1 sigma per axis) or measure with a sphered that reports it");
    reg::Observation o;
    o.label = label;
    o.flange = row.pose;
    o.sphere_cam_mm = *m.position_mm;
    o.sphere_cov_mm2 = sig.cwiseAbs2().asDiagonal();
    obs.push_back(o);
  }
  for (const auto& l : left_out) std::cout << "left out: " << l << "\n";

  reg::SolveOptions opt;
  opt.robot.translation_mm = a.robot_mm;
  opt.robot.rotation_deg = a.robot_deg;
  opt.outlier_sigma = a.outlier_sigma;
  const reg::Solution s = reg::solve_registration(obs, opt);

  std::cout << "poses: " << poses.rows.size() << " in the file, " << obs.size() << " with a sphere, " << s.poses_used
            << " used (convention " << enum_name(reg::kPoseConventionNames, poses.convention) << ")\n\n";
  std::cout << "residuals, base frame (mm; normalised = |r| in units of the pose's expected sigma):\n";
  std::printf("  %-28s %10s %10s %10s %9s %10s\n", "pose", "x", "y", "z", "|r|", "normalised");
  for (const auto& r : s.residuals)
    std::printf("  %-28s %s %9.4f %10.2f%s\n", r.label.c_str(), f3(r.residual_mm, 4).c_str(), r.norm_mm, r.normalised,
                r.outlier ? "  OUTLIER (left out)" : "");
  std::printf("\nRMS residual %.4f mm over %d poses; chi2 %.1f for %d degrees of freedom (factor %.2f)\n", s.rms_mm,
              s.poses_used, s.chi2, s.dof, s.variance_factor);
  if (s.robust_scale > 1)
    std::printf("the residuals are %.2fx the stated noise (median-based): outliers are judged above %.1f\n",
                s.robust_scale, a.outlier_sigma * s.robust_scale);
  for (const auto& w : s.warnings) std::cout << "warning: " << w << "\n";
  std::cout << "\ncamera -> base (a camera-frame point x is at R x + t in the base frame):\n";
  for (int r = 0; r < 3; ++r) std::printf("  R  [%12.9f %12.9f %12.9f]\n", s.R(r, 0), s.R(r, 1), s.R(r, 2));
  std::printf("  t  %s mm\n", f3(s.t_mm, 4).c_str());
  std::printf("  1 sigma: translation %s mm, rotation %s deg (about base x, y, z)\n",
              f3(s.sigma_translation_mm, 4).c_str(), f3(s.sigma_rotation_deg, 5).c_str());
  std::printf("sphere centre on the flange: %s mm, 1 sigma %s mm\n", f3(s.flange_offset_mm, 4).c_str(),
              f3(s.sigma_offset_mm, 4).c_str());
  // The camera frame in the robot's own notation (for a base / user frame).
  reg::FlangePose cam{s.R, s.t_mm};
  const auto v = reg::from_flange_pose(poses.convention, cam);
  const auto cols = reg::pose_columns(poses.convention);
  std::cout << "camera frame in the robot's " << enum_name(reg::kPoseConventionNames, poses.convention) << " notation:";
  for (std::size_t i = 0; i < v.size(); ++i) std::printf(" %s=%.6g", cols[i], v[i]);
  std::cout << "\n\npose set (sd of the sphere positions along their principal axes " << f3(s.spread.position_sd_mm, 1)
            << " mm; RMS flange rotation about its principal axes " << f3(s.spread.rotation_rms_deg, 1) << " deg):\n";
  for (const auto& adv : s.spread.advice) std::cout << "  recommendation: " << adv << "\n";

  std::ostringstream comment;
  comment << "written by sphered-register " << sphered::kVersion << " from " << a.poses << " and " << src << "\n"
          << "convention " << enum_name(reg::kPoseConventionNames, poses.convention) << ", robot sigma " << a.robot_mm
          << " mm / " << a.robot_deg << " deg";
  const std::string yaml = reg::registration_yaml(s, comment.str());
  if (!a.output.empty()) {
    std::ofstream out(a.output, std::ios::trunc);
    out << yaml;
    out.flush();
    if (!out) {
      std::cerr << "sphered-register: cannot write " << a.output << "\n";
      return 1;
    }
    std::cout << "\nwrote " << a.output << " (paste its registration: block into sphered.yaml)\n";
  } else {
    std::cout << "\n" << yaml;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_level(spdlog::level::warn);
  try {
    Args a;
    if (!parse_args(argc, argv, a)) return 0;
    return run(a);
  } catch (const reg::InputError& e) {
    std::cerr << "sphered-register: " << e.what() << "\n";
    return 2;
  } catch (const sphered::ConfigError& e) {
    std::cerr << "sphered-register: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "sphered-register: " << e.what() << "\n";
    return 1;
  }
}
