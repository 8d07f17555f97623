#pragma once
// The last stage of a frame: which sphere is which. Targets first (by their
// geometry, target_match.hpp; pose and scale error, target_pose.hpp), then
// continuity for every other sphere, then the distances keyed by those ids.
// Stateful (the previous frame's spheres, the running scale errors): one
// Identifier per Pipeline, called from the measurement thread only.
#include <deque>
#include <optional>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/measurement.hpp"
#include "targets/target_match.hpp"
#include "targets/target_spec.hpp"

namespace sphered {

// The 3x3 covariance of a sphere's position_mm from its per-axis 1 sigma
// (SphereResult::sigma_mm); nullopt when the sphere is not valid or has no
// finite sigma. See identify.cpp for how the correlations are restored.
std::optional<cv::Matx33d> sphere_covariance(const SphereResult& s);

// A sphere centre's covariance from its per-axis 1 sigma alone. A monocular
// sphere's error is mostly along its line of sight (the range comes from the
// image size) and small and near-isotropic across it, so the covariance is
// modelled as a I + b n n^T with n the unit ray to the centre; a and b are the
// least-squares fit of the three per-axis variances (a + b n_i^2 = sigma_i^2).
// Exact when the transverse error is isotropic; it restores the strong x-z
// and y-z correlation of an off-axis sphere that the per-axis sigmas lose.
// nullopt when a sigma is not finite or the position is at the origin.
std::optional<cv::Matx33d> covariance_from_axis_sigma(const cv::Vec3d& position_mm, const cv::Vec3d& sigma_mm);

// Continuity between frames. Two sphere centres are never closer than two
// radii, so a sphere that moved less than one radius since the last frame is
// nearer its old centre than any other sphere can be: the gate is
// radius + continuity_sigma x the two positions' combined 1 sigma, in 3D for
// valid spheres; a sphere without a position (rejected) is followed by its
// image centre, gated by its image semi-minor axis.
struct IdentifyParams {
  std::vector<TargetSpec> targets;  // targets:
  double radius_mm = 14.0;          // sphere.radius_mm
  double continuity_sigma = 5;
};

class Identifier {
 public:
  explicit Identifier(IdentifyParams params);
  // Sets every sphere's id (and target, target_sphere), sorts m.spheres by id,
  // replaces m.distances (every pair of valid spheres, a < b by id) and fills
  // m.targets (one per configured target). Never throws on bad data.
  void identify(Measurement& m);
  // Forget the previous frame (ids start afresh; scale history is kept: it is
  // a property of the calibration, not of the tracking).
  void reset_tracking() { tracks_.clear(); }
  const IdentifyParams& params() const { return params_; }

 private:
  struct Track {
    int id;
    bool has_position;
    cv::Vec3d position_mm;
    double sigma_mm;  // 3D 1 sigma (0 when unknown)
    cv::Point2d center_px;
    double semi_minor_px;
  };
  void assign_continuity(Measurement& m, std::vector<bool>& assigned, std::vector<bool>& id_used) const;
  void running_scale(std::size_t t, TargetResult& r);

  IdentifyParams params_;
  std::vector<Track> tracks_;
  // Per target: (scale error ppm, its variance) of the last scale_window frames.
  std::vector<std::deque<std::pair<double, double>>> scale_history_;
};

}  // namespace sphered
