#pragma once
// A configured rigid target (config `targets:`, man 5 sphered.yaml) and the
// start-up checks on a set of them. Parsing throws ConfigError (start-up only);
// everything else here is pure.
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace sphered {
class ConfigSection;

struct TargetSpec {
  std::string name;                   // targets[].name: unique, [A-Za-z0-9_-]+
  std::vector<cv::Vec3d> spheres_mm;  // targets[].spheres: centres in target coordinates, >= 3
  // targets[].max_scale_error_ppm: the running scale error (measured against
  // nominal inter-sphere distances) above which the calibration alarm is set;
  // 0 = no alarm.
  double max_scale_error_ppm = 1000;
  // targets[].geometry_sigma_mm: 1 sigma per axis of each nominal centre (how
  // well the geometry is known: manufacturing, or a taught geometry's scatter).
  // Added to every sphere's measured covariance in the matching and the pose.
  double geometry_sigma_mm = 0.005;
  // targets[].match_tolerance_mm and match_sigma: a measured inter-sphere
  // distance d matches a nominal D when |d - D| <= match_tolerance_mm +
  // match_sigma * sigma_d (sigma_d from the two spheres' covariances along
  // their line). The tolerance absorbs what no sigma sees (a sphere pressed in
  // a little deeper than drawn); the config check refuses geometries whose
  // distances agree within 2 x match_tolerance_mm.
  double match_tolerance_mm = 0.3;
  double match_sigma = 5;
  // targets[].outlier_sigma: a matched sphere whose residual (Mahalanobis,
  // against the pose of the others) exceeds this is left out and reported.
  double outlier_sigma = 4;
  // targets[].scale_window: frames in the running scale error.
  int scale_window = 100;
};

// 1-64 characters of A-Z, a-z, 0-9, '_' and '-'.
bool valid_target_name(const std::string& name);

// Parses `targets:` (a list of mappings; missing = none). Checks each target
// and the set (check_targets); throws ConfigError naming key, value and rule.
std::vector<TargetSpec> parse_targets(ConfigSection& root);

// The start-up checks, also for a taught geometry: every target has >= 3
// spheres no two closer than 1 mm, no three on one line; no two targets share a
// name; and no ordering of three spheres of one target (other than the
// identity) nor of any target's three spheres onto another's has all three
// distances within 2 x match_tolerance_mm: such spheres could not be told apart
// whenever only those three are in view. Returns "" when fine, else the rule
// broken (naming targets and sphere indices); `key` receives the config key.
std::string check_targets(const std::vector<TargetSpec>& targets, std::string* key = nullptr);

// The first sphere id of target t: targets' spheres are numbered in config
// order, target 0 from 0. Spheres not on a target get ids from
// total_target_spheres() up.
int target_first_id(const std::vector<TargetSpec>& targets, std::size_t t);
int total_target_spheres(const std::vector<TargetSpec>& targets);

}  // namespace sphered
