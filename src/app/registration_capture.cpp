#include "app/registration_capture.hpp"

#include <cstdio>
#include <filesystem>
#include <sstream>

#include <spdlog/spdlog.h>

#include "io/jsonl.hpp"
#include "sphered/error.hpp"

namespace sphered {

std::optional<registration::PoseConvention> pose_convention_from_code(std::uint16_t code) {
  switch (code) {
    case 1: return registration::PoseConvention::kuka;
    case 2: return registration::PoseConvention::abb;
    case 3: return registration::PoseConvention::fanuc;
    case 4: return registration::PoseConvention::ur;
    default: return std::nullopt;
  }
}

RegistrationCapture::RegistrationCapture(const std::string& dir) : dir_(dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  const fs::path pp = fs::path(dir) / "poses.csv", mp = fs::path(dir) / "measurements.jsonl";
  // A capture resumed after a restart keeps its convention: read it back.
  if (fs::exists(pp, ec) && fs::file_size(pp, ec) > 0) {
    try {
      convention_ = registration::read_pose_csv(pp.string()).convention;
    } catch (const registration::InputError& e) {
      throw StartupError("output.registration_capture: " + pp.string() + " exists but is not a pose file: " + e.what());
    }
  }
  poses_.open(pp, std::ios::app);
  meas_.open(mp, std::ios::app);
  if (!poses_ || !meas_)
    throw StartupError("output.registration_capture: cannot write " + pp.string() + " and " + mp.string());
  spdlog::info("registration capture: robot poses and their results go to {} and {}", pp.string(), mp.string());
}

bool RegistrationCapture::record(const modbus::RobotPoseSample& pose, const PublishedResult& result) {
  const auto conv = pose_convention_from_code(pose.convention);
  if (!conv) {
    spdlog::warn(
        "registration capture: pose {}: convention code {} (holding 11) is not 1 kuka, 2 abb, 3 fanuc or 4 ur: "
        "not recorded",
        pose.index, pose.convention);
    return false;
  }
  if (convention_ && *convention_ != *conv) {
    spdlog::warn("registration capture: pose {}: convention {} differs from the file's {}: not recorded", pose.index,
                 enum_name(registration::kPoseConventionNames, *conv),
                 enum_name(registration::kPoseConventionNames, *convention_));
    return false;
  }
  const auto cols = registration::pose_columns(*conv);
  std::vector<double> vals(pose.values.begin(), pose.values.begin() + static_cast<std::ptrdiff_t>(cols.size()));
  try {
    (void)registration::to_flange_pose(*conv, vals);  // the same checks sphered-register makes
  } catch (const registration::InputError& e) {
    spdlog::warn("registration capture: pose {}: {}: not recorded", pose.index, e.what());
    return false;
  }
  if (!convention_) {
    poses_ << "# recorded live by sphered (robot pose registers, docs/registration.md)\nconvention: "
           << enum_name(registration::kPoseConventionNames, *conv) << "\nframe";
    for (const char* c : cols) poses_ << "," << c;
    poses_ << "\n";
    convention_ = conv;
  }
  char name[64];
  std::snprintf(name, sizeof name, "pose_%05u_seq%llu", static_cast<unsigned>(pose.index),
                static_cast<unsigned long long>(result.result_seq));
  std::ostringstream line;
  line.precision(9);
  line << name;
  for (double v : vals) line << "," << v;
  Measurement m = result.measurement;
  m.frame.name = name;
  poses_ << line.str() << "\n";
  meas_ << to_json_line(m) << "\n";
  poses_.flush();
  meas_.flush();
  if (!poses_ || !meas_) {
    spdlog::warn("registration capture: writing pose {} to {} failed", pose.index, dir_);
    return false;
  }
  ++recorded_;
  spdlog::info("registration capture: pose {} recorded with result {} ({} spheres)", pose.index, result.result_seq,
               m.spheres.size());
  return true;
}

}  // namespace sphered
