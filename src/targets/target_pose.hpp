#pragma once
// The 6-DoF pose of a rigid target from its matched spheres: closed form
// (Umeyama, Eigen::umeyama, unweighted) as the start, then Gauss-Newton on
// the weighted least squares sum_k r_k^T W_k r_k with r_k = R P_k + t - Q_k and
// W_k = (C_k + geometry_sigma^2 I)^-1, the per-sphere covariances. The pose
// covariance is the inverse of the normal matrix at the solution
// (TargetPose::covariance: rotation about the camera axes, then translation).
// Pure functions; thread-safe.
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/target.hpp"
#include "targets/target_match.hpp"
#include "targets/target_spec.hpp"

namespace sphered {

struct PoseFit {
  bool ok = false;
  std::string reason;  // why !ok
  TargetPose pose;
  double chi2 = 0;                     // sum_k r_k^T W_k r_k at the solution
  std::vector<cv::Vec3d> residual_mm;  // Q_k - (R P_k + t), per input point
  int iterations = 0;
};

// nominal[k] (target frame) <-> measured[k] (camera frame), cov[k] its 3x3
// covariance (each must be positive definite after adding geometry_sigma_mm^2 I).
// Needs >= 3 points not on one line.
PoseFit fit_pose(std::span<const cv::Vec3d> nominal, std::span<const cv::Vec3d> measured,
                 std::span<const cv::Matx33d> cov, double geometry_sigma_mm);

// A matched target to a TargetResult: the pose from every matched sphere
// that has a covariance, then the k-sigma outlier test (TargetSpec::
// outlier_sigma): with >= 4 spheres each sphere's residual against the pose
// of the others (leave-one-out, with that pose's uncertainty), the worst
// above k left out and the pose fitted again while >= 3 remain; with 3 the
// chi2 of the fit against k^2 (a sphere moved, but which one cannot be told).
// The ids in TargetResult::spheres are the measured spheres' ids. Fills the
// frame's scale error (scale_error_ppm) from the used spheres' distances;
// the running scale error is the caller's (it has the history).
TargetResult solve_target(const TargetSpec& target, const TargetMatch& match, std::span<const MeasuredSphere> spheres);

// The weighted mean relative error (measured - nominal) / nominal of the
// inter-sphere distances among `index` (ppm), and its 1 sigma (treating the
// pairs as independent, which understates it somewhat when spheres share
// pairs). {NaN, NaN} with fewer than 2 spheres.
std::pair<double, double> scale_error_ppm(const TargetSpec& target, std::span<const int> index,
                                          std::span<const MeasuredSphere> spheres);

}  // namespace sphered
