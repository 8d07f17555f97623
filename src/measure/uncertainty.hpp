#pragma once
// Per-sphere uncertainty: the ellipse fit's parameter covariance
// (EllipseFit::param_cov) propagated through the sphere geometry to the
// corrected centre (px) and the 3D centre (mm). The model is described in
// docs/accuracy.md. Pure; thread-safe.
#include <array>
#include <span>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "measure/conic_fit.hpp"
#include "measure/sphere.hpp"

namespace sphered {

struct SphereSigma {
  bool ok = false;
  cv::Point2d sigma_px;    // 1 sigma of the corrected centre, undistorted px
  cv::Vec3d sigma_mm;      // 1 sigma of the 3D centre per camera axis
  cv::Matx33d cov_mm;      // the 3D centre's full covariance, mm^2 (a target's pose weights by it)
  double sigma_3d_mm = 0;  // sqrt of the covariance's trace: RMS of the 3D error
};

// cov: covariance of (cx, cy, l11, l12, l22) of `ellipse` (EllipseFit::param_cov).
// A central-difference Jacobian of the configured solver (the tangent method
// is linearised through the cone solution it starts from, which it equals to
// first order on a sphere's image).
SphereSigma propagate_sphere_sigma(const Ellipse& ellipse, const std::array<double, 25>& cov, CenterMethod method,
                                   const CameraModel& cam, double radius_mm);

// The tangent-ray fit's covariance at its solution X: residuals
// |X - (n.X) n| - R of the unit rays n through the edge points (mm at the
// sphere), cov(X) = s^2 tau (J^T J)^-1 with tau the fit's edge-point
// correlation (EllipseFit::corr_points); the centre's through the projection.
// For a partial arc, where the ellipse's two extra shape parameters are
// poorly held and the sphere model (3 parameters) is not.
SphereSigma tangent_sphere_sigma(std::span<const cv::Point2d> edge_undist_px, const CameraModel& cam, double radius_mm,
                                 const cv::Vec3d& X_mm, double corr_points);

// Partial occlusion: the free arc gives two estimates of one sphere, the
// tangent-ray fit (3 parameters; `primary`) and the cone on the free arc's
// ellipse (5 parameters, less precise; `check`). When the model is right they
// differ by noise; an edge bent near the junctions moves them differently.
// chi2 = d^T (C_p + C_c)^-1 d of their difference d (3 dof). Beyond
// kModelAgreementChi2 (the mean of chi2(3)) the primary's covariance grows by
// (1 - kModelAgreementChi2 / chi2) d d^T: continuous in chi2 (no switch that
// a rounding difference can flip), the whole disagreement once it is large.
// Thread-safe, pure.
// The widened sigma then meets sphere.max_sigma_mm like any other.
inline constexpr double kModelAgreementChi2 = 3.0;
struct ModelAgreement {
  bool ok = false;
  double chi2 = 0;         // of the difference, 3 dof
  double distance_mm = 0;  // |d|
  SphereSigma widened;     // the primary's sigma, grown as above (ok = false when !ok)
};
ModelAgreement check_model_agreement(const cv::Vec3d& primary_mm, const SphereSigma& primary, const cv::Vec3d& check_mm,
                                     const SphereSigma& check, const CameraModel& cam);

// The smallest covariance (in the whitened sense) that is at least each of
// a's and b's in every direction: C = L U max(Lambda, 1) U^T L^T with
// a = L L^T and U Lambda U^T = L^-1 b L^-T. For two estimates of one sphere
// whose covariances have different shapes (the tangent rays' and the partial
// rim ellipse's), neither's correlation structure can be trusted alone: the
// larger trace kept the other's thin direction (an off-axis sphere's lateral
// sigma 0.002 mm against an error of 0.018 mm). Thread-safe, pure; a, b at X.
SphereSigma cover_sigma(const SphereSigma& a, const SphereSigma& b, const cv::Vec3d& X_mm, const CameraModel& cam);

}  // namespace sphered
