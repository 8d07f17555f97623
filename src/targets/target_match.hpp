#pragma once
// Which measured spheres are which sphere of a rigid target: by their mutual
// distances only, so the answer does not depend on the target's rotation (nor
// on a mirror image; three spheres are always congruent to their mirror image
// up to a rotation, and check_targets refuses geometries where that matters).
// Pure functions; thread-safe.
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "targets/target_spec.hpp"

namespace sphered {

// A measured sphere as the target code sees it. cov: 3x3 covariance of
// position_mm (camera frame, mm^2); nullopt when the measurement has no
// uncertainty (such a sphere is matched with match_tolerance_mm alone and
// cannot take part in a pose).
struct MeasuredSphere {
  int id = -1;
  cv::Vec3d position_mm{0, 0, 0};
  std::optional<cv::Matx33d> cov;
};

struct TargetMatch {
  // One entry per configured sphere: index into the measured spheres, or -1.
  std::vector<int> index;
  int matched = 0;
  // Two different assignments fit equally well (always so with 2 spheres:
  // which end is which); then `index` is the first one found.
  bool ambiguous = false;
  // With exactly 2 matched: the distance is usable (it matched one nominal
  // distance of this target only), even though the ends are not identified.
  bool distance_only = false;
  double cost = 0;  // sum of squared normalised distance errors of `index`
};

// 1 sigma of the measured distance between a and b along their line, with
// the geometry's own sigma (geometry_sigma_mm per axis, per sphere) added.
double distance_sigma_mm(const MeasuredSphere& a, const MeasuredSphere& b, double geometry_sigma_mm);

// The largest set of measured spheres whose mutual distances all match the
// target's (TargetSpec::match_tolerance_mm + match_sigma * sigma). Spheres
// with excluded[i] true are not considered (taken by another target).
// Bounded search: the cost grows with the number of candidates; with the
// config limits (16 spheres a target, 16 blobs a frame) and distinct
// distances it visits a few hundred nodes. At most max_nodes are visited;
// beyond that the match is reported ambiguous.
TargetMatch match_target(const TargetSpec& target, std::span<const MeasuredSphere> spheres,
                         const std::vector<bool>& excluded = {}, long max_nodes = 2'000'000);

// Every target against one frame: the target with the most matched spheres
// (then the lowest cost) takes its spheres first, the others are matched again
// without them. Result in config order.
std::vector<TargetMatch> match_targets(const std::vector<TargetSpec>& targets, std::span<const MeasuredSphere> spheres);

}  // namespace sphered
