#include "registration/robot_pose.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include <Eigen/Geometry>

namespace sphered::registration {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

constexpr std::array<const char*, 6> kKukaCols{"X", "Y", "Z", "A", "B", "C"};
constexpr std::array<const char*, 7> kAbbCols{"x", "y", "z", "q1", "q2", "q3", "q4"};
constexpr std::array<const char*, 6> kFanucCols{"X", "Y", "Z", "W", "P", "R"};
constexpr std::array<const char*, 6> kUrCols{"x", "y", "z", "rx", "ry", "rz"};

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

std::span<const char* const> pose_columns(PoseConvention c) {
  switch (c) {
    case PoseConvention::kuka: return kKukaCols;
    case PoseConvention::abb: return kAbbCols;
    case PoseConvention::fanuc: return kFanucCols;
    case PoseConvention::ur: return kUrCols;
  }
  return kKukaCols;
}

Eigen::Matrix3d rot_x(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d rot_y(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }
Eigen::Matrix3d rot_z(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

FlangePose to_flange_pose(PoseConvention c, std::span<const double> v) {
  const auto cols = pose_columns(c);
  if (v.size() != cols.size())
    throw InputError(std::string(enum_name(kPoseConventionNames, c)) + " pose needs " + std::to_string(cols.size()) +
                     " values, got " + std::to_string(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) throw InputError(std::string("pose value ") + cols[i] + " is not a finite number");
  FlangePose p;
  p.t_mm = Eigen::Vector3d(v[0], v[1], v[2]);
  switch (c) {
    case PoseConvention::kuka: p.R = rot_z(v[3] * kDeg) * rot_y(v[4] * kDeg) * rot_x(v[5] * kDeg); break;
    case PoseConvention::fanuc: p.R = rot_z(v[5] * kDeg) * rot_y(v[4] * kDeg) * rot_x(v[3] * kDeg); break;
    case PoseConvention::abb: {
      const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);  // w, x, y, z
      if (std::abs(q.norm() - 1.0) > 1e-3)
        throw InputError("quaternion q1..q4 has norm " + std::to_string(q.norm()) +
                         ": must be a unit quaternion (|q| = 1 within 1e-3)");
      p.R = q.normalized().toRotationMatrix();
      break;
    }
    case PoseConvention::ur: {
      p.t_mm *= 1000.0;  // UR reports metres
      const Eigen::Vector3d rv(v[3], v[4], v[5]);
      const double angle = rv.norm();
      p.R = angle < 1e-15 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(angle, rv / angle).toRotationMatrix();
      break;
    }
  }
  return p;
}

std::vector<double> from_flange_pose(PoseConvention c, const FlangePose& p) {
  const Eigen::Matrix3d& R = p.R;
  std::vector<double> v{p.t_mm.x(), p.t_mm.y(), p.t_mm.z()};
  switch (c) {
    case PoseConvention::kuka:
    case PoseConvention::fanuc: {
      // R = Rz(a) Ry(b) Rx(g): r20 = -sin b, r10 / r00 = tan a, r21 / r22 = tan g.
      const double b = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
      double a = std::atan2(R(1, 0), R(0, 0)), g = std::atan2(R(2, 1), R(2, 2));
      if (std::abs(std::cos(b)) < 1e-9) {  // gimbal lock: only a -/+ g is defined; g = 0
        a = std::atan2(-R(0, 1), R(1, 1));
        g = 0;
      }
      if (c == PoseConvention::kuka)
        v.insert(v.end(), {a / kDeg, b / kDeg, g / kDeg});
      else
        v.insert(v.end(), {g / kDeg, b / kDeg, a / kDeg});
      break;
    }
    case PoseConvention::abb: {
      Eigen::Quaterniond q(R);
      if (q.w() < 0) q.coeffs() *= -1;
      v.insert(v.end(), {q.w(), q.x(), q.y(), q.z()});
      break;
    }
    case PoseConvention::ur: {
      for (double& x : v) x /= 1000.0;
      const Eigen::AngleAxisd aa(R);
      const Eigen::Vector3d rv = aa.axis() * aa.angle();
      v.insert(v.end(), {rv.x(), rv.y(), rv.z()});
      break;
    }
  }
  return v;
}

PoseFile parse_pose_csv(const std::string& text, const std::string& origin) {
  PoseFile f;
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  bool have_convention = false, have_header = false, frame_col = false;
  std::vector<std::string> header;
  const auto where = [&](int n) { return origin + ":" + std::to_string(n) + ": "; };
  while (std::getline(in, raw)) {
    ++line_no;
    const std::string line = trim(raw);
    if (line.empty() || line[0] == '#') continue;
    if (!have_convention) {
      const auto colon = line.find(':');
      if (colon == std::string::npos || lower(trim(line.substr(0, colon))) != "convention")
        throw InputError(where(line_no) + "'" + line +
                         "': the first line must be 'convention: NAME' with NAME one of " +
                         enum_names(kPoseConventionNames));
      const std::string name = lower(trim(line.substr(colon + 1)));
      const auto c = enum_value(kPoseConventionNames, name);
      if (!c)
        throw InputError(where(line_no) + "convention '" + name + "' is unknown: must be one of " +
                         enum_names(kPoseConventionNames));
      f.convention = *c;
      have_convention = true;
      continue;
    }
    const auto cells = split_csv(line);
    const auto cols = pose_columns(f.convention);
    if (!have_header) {
      header = cells;
      frame_col = !header.empty() && lower(header[0]) == "frame";
      std::vector<std::string> want{"frame"};
      for (const char* c : cols) want.emplace_back(c);
      const std::size_t skip = frame_col ? 0 : 1;
      bool ok = header.size() + skip == want.size();
      for (std::size_t i = 0; ok && i < header.size(); ++i) ok = lower(header[i]) == lower(want[i + skip]);
      if (!ok) {
        std::string w;
        for (const auto& s : want) w += (w.empty() ? "" : ",") + s;
        throw InputError(where(line_no) + "header '" + line + "' does not match convention " +
                         enum_name(kPoseConventionNames, f.convention) + ": must be '" + w + "' (frame optional)");
      }
      have_header = true;
      continue;
    }
    if (cells.size() != header.size())
      throw InputError(where(line_no) + "'" + line + "': " + std::to_string(cells.size()) +
                       " columns, the header has " + std::to_string(header.size()));
    PoseRow row;
    row.line = line_no;
    std::vector<double> vals;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (frame_col && i == 0) {
        row.frame = cells[0];
        continue;
      }
      std::size_t used = 0;
      double d = 0;
      try {
        d = std::stod(cells[i], &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used == 0 || used != cells[i].size() || !std::isfinite(d))
        throw InputError(where(line_no) + "column " + header[i] + " = '" + cells[i] + "': must be a finite number");
      vals.push_back(d);
    }
    try {
      row.pose = to_flange_pose(f.convention, vals);
    } catch (const InputError& e) {
      throw InputError(where(line_no) + e.what());
    }
    f.rows.push_back(std::move(row));
  }
  if (!have_convention) throw InputError(origin + ": no 'convention: NAME' line (empty file?)");
  if (!have_header) throw InputError(origin + ": no CSV header after the convention line");
  return f;
}

PoseFile read_pose_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot read the pose file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_pose_csv(ss.str(), path);
}

}  // namespace sphered::registration
