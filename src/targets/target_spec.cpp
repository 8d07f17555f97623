#include "targets/target_spec.hpp"

#include <algorithm>
#include <cctype>
#include <array>
#include <cmath>
#include <set>
#include <sstream>

#include "sphered/config_section.hpp"
#include "sphered/error.hpp"

namespace sphered {

namespace {

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

}  // namespace

bool valid_target_name(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  return std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '-'; });
}

namespace {

std::vector<cv::Vec3d> parse_spheres(ConfigSection& s) {
  const std::string rule = "must be a list of at least 3 sphere centres [x, y, z] (mm, finite numbers)";
  YAML::Node n = s.raw("spheres");
  if (!n) s.fail("spheres", "<missing>", "required: " + rule);
  if (!n.IsSequence() || n.size() < 3) s.fail("spheres", ConfigSection::render(n), rule);
  if (n.size() > 16) s.fail("spheres", ConfigSection::render(n), "at most 16 spheres per target");
  std::vector<cv::Vec3d> out;
  for (const auto& p : n) {
    cv::Vec3d c;
    if (!p.IsSequence() || p.size() != 3) s.fail("spheres", ConfigSection::render(n), rule);
    for (int k = 0; k < 3; ++k) {
      double v = 0;
      if (!p[k].IsScalar() || !YAML::convert<double>::decode(p[k], v) || !std::isfinite(v) || std::abs(v) > 1e5)
        s.fail("spheres", ConfigSection::render(n), rule);
      c[k] = v;
    }
    out.push_back(c);
  }
  return out;
}

double dist(const cv::Vec3d& a, const cv::Vec3d& b) { return cv::norm(a - b); }

// The largest difference between the three distances of (a0, a1, a2) in A and
// (b0, b1, b2) in B.
double triangle_gap(const std::vector<cv::Vec3d>& A, const std::array<int, 3>& a, const std::vector<cv::Vec3d>& B,
                    const std::array<int, 3>& b) {
  double g = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) g = std::max(g, std::abs(dist(A[a[i]], A[a[j]]) - dist(B[b[i]], B[b[j]])));
  return g;
}

std::string triple(const std::array<int, 3>& t) {
  return std::to_string(t[0]) + ", " + std::to_string(t[1]) + ", " + std::to_string(t[2]);
}

}  // namespace

int target_first_id(const std::vector<TargetSpec>& targets, std::size_t t) {
  int id = 0;
  for (std::size_t i = 0; i < t && i < targets.size(); ++i) id += static_cast<int>(targets[i].spheres_mm.size());
  return id;
}

int total_target_spheres(const std::vector<TargetSpec>& targets) { return target_first_id(targets, targets.size()); }

std::string check_targets(const std::vector<TargetSpec>& targets, std::string* key) {
  const auto at = [&](std::size_t t, const char* field) {
    if (key) *key = "targets[" + std::to_string(t) + "]." + field;
  };
  std::set<std::string> names;
  for (std::size_t t = 0; t < targets.size(); ++t) {
    const TargetSpec& T = targets[t];
    if (!names.insert(T.name).second) {
      at(t, "name");
      return "two targets are named '" + T.name + "': names must be unique";
    }
    const auto& P = T.spheres_mm;
    if (P.size() < 3) {
      at(t, "spheres");
      return "target '" + T.name + "' has " + std::to_string(P.size()) +
             " spheres: a pose needs at least 3 (and 4 to tell which one moved)";
    }
    for (std::size_t i = 0; i < P.size(); ++i)
      for (std::size_t j = i + 1; j < P.size(); ++j)
        if (dist(P[i], P[j]) < 1.0) {
          at(t, "spheres");
          return "target '" + T.name + "': spheres " + std::to_string(i) + " and " + std::to_string(j) +
                 " are closer than 1 mm";
        }
    // A target on one line has no rotation about that line: no pose.
    double best_area = 0;
    for (std::size_t i = 0; i < P.size(); ++i)
      for (std::size_t j = i + 1; j < P.size(); ++j)
        for (std::size_t k = j + 1; k < P.size(); ++k) {
          const cv::Vec3d n = (P[j] - P[i]).cross(P[k] - P[i]);
          const double longest = std::max({dist(P[i], P[j]), dist(P[i], P[k]), dist(P[j], P[k])});
          best_area = std::max(best_area, cv::norm(n) / (longest * longest));
        }
    if (best_area < 0.05) {
      at(t, "spheres");
      return "target '" + T.name + "': the spheres lie (nearly) on one line: no pose about that line";
    }
  }
  // Ambiguity: ordered triples of one target against triples of another (or
  // of the same one, other than the identity). Triples suffice: any larger
  // consistent assignment contains a consistent triple, and three spheres are
  // the fewest that make a pose.
  for (std::size_t ta = 0; ta < targets.size(); ++ta) {
    for (std::size_t tb = ta; tb < targets.size(); ++tb) {
      const auto& A = targets[ta].spheres_mm;
      const auto& B = targets[tb].spheres_mm;
      const double tol_max = 2 * std::max(targets[ta].match_tolerance_mm, targets[tb].match_tolerance_mm);
      for (int a0 = 0; a0 < static_cast<int>(A.size()); ++a0)
        for (int a1 = a0 + 1; a1 < static_cast<int>(A.size()); ++a1)
          for (int a2 = a1 + 1; a2 < static_cast<int>(A.size()); ++a2) {
            const std::array<int, 3> a{a0, a1, a2};
            const int nb = static_cast<int>(B.size());
            for (int b0 = 0; b0 < nb; ++b0)
              for (int b1 = 0; b1 < nb; ++b1)
                for (int b2 = 0; b2 < nb; ++b2) {
                  if (b0 == b1 || b0 == b2 || b1 == b2) continue;
                  const std::array<int, 3> b{b0, b1, b2};
                  if (ta == tb && a == b) continue;
                  if (triangle_gap(A, a, B, b) > tol_max) continue;
                  at(tb, "spheres");
                  const std::string what = ta == tb
                                               ? "target '" + targets[ta].name + "'"
                                               : "targets '" + targets[ta].name + "' and '" + targets[tb].name + "'";
                  return what + " are ambiguous: spheres (" + triple(a) + ") of '" + targets[ta].name +
                         "' and spheres (" + triple(b) + ") of '" + targets[tb].name +
                         "' have the same distances within 2 x match_tolerance_mm (" + fmt(tol_max) +
                         " mm), so whenever only these three are in view they cannot be told apart: make the "
                         "inter-sphere distances differ (by several mm) or lower match_tolerance_mm";
                }
          }
    }
  }
  return "";
}

std::vector<TargetSpec> parse_targets(ConfigSection& root) {
  std::vector<TargetSpec> out;
  if (!root.has("targets")) return out;
  YAML::Node n = root.raw("targets");
  if (n.IsNull()) return out;
  if (!n.IsSequence()) root.fail("targets", ConfigSection::render(n), "must be a list of targets {name, spheres, ...}");
  if (n.size() > 4) root.fail("targets", ConfigSection::render(n), "at most 4 targets (one Modbus target block each)");
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string path = "targets[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) root.fail(path, ConfigSection::render(n[i]), "must be a mapping {name, spheres, ...}");
    ConfigSection s(n[i], path);
    TargetSpec t;
    t.name = s.string("name", "");
    if (!valid_target_name(t.name))
      s.fail("name", "'" + t.name + "'", "required: 1-64 characters of A-Z, a-z, 0-9, '_' and '-'");
    t.spheres_mm = parse_spheres(s);
    t.max_scale_error_ppm = s.number("max_scale_error_ppm", t.max_scale_error_ppm, 0, 1e6);
    t.geometry_sigma_mm = s.number("geometry_sigma_mm", t.geometry_sigma_mm, 0, 10);
    t.match_tolerance_mm = s.number("match_tolerance_mm", t.match_tolerance_mm, 0.001, 100);
    t.match_sigma = s.number("match_sigma", t.match_sigma, 1, 100);
    t.outlier_sigma = s.number("outlier_sigma", t.outlier_sigma, 1, 100);
    t.scale_window = static_cast<int>(s.integer("scale_window", t.scale_window, 1, 100000));
    s.finish();
    out.push_back(std::move(t));
  }
  std::string key;
  if (std::string why = check_targets(out, &key); !why.empty()) {
    // The value shown is the offending target's spheres.
    const std::size_t open = key.find('['), close = key.find(']');
    const std::size_t t = std::stoul(key.substr(open + 1, close - open - 1));
    const bool name_key = key.ends_with(".name");
    throw ConfigError(key, name_key ? "'" + out[t].name + "'" : ConfigSection::render(n[t]["spheres"]), why);
  }
  return out;
}

}  // namespace sphered
