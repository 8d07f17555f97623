#include "eval/crb.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include <Eigen/Dense>

namespace sphered::eval {

namespace {

constexpr double kPi = std::numbers::pi;

// Parameters of the 1D radial profile: shift (outward, px), blur sd, background,
// step at the limb, ramp amplitude (the limb's rise inside; 0 and fixed for a
// flat step).
using Theta = std::array<double, 5>;

// The noiseless mean at signed distance d (px, + outside) from the
// silhouette: the sharp profile (background outside; inside step + ramp *
// sqrt(1 - (r/rho)^2), the Lambert cosine for light from the camera) blurred
// by a Gaussian of sd sqrt(sigma^2 + 1/12) (PSF and pixel area), then clipped
// to [0, 255] like the 8-bit frame.
double profile(const Theta& th, double d, double rho, bool clip) {
  const double shift = th[0], sig = th[1], bg = th[2], step = th[3], ramp = th[4];
  const double se = std::sqrt(sig * sig + 1.0 / 12.0);
  // Step part in closed form.
  double v = bg + step * 0.5 * std::erfc((d - shift) / (se * std::numbers::sqrt2));
  if (ramp != 0) {
    // Ramp part: integral over the inside t < shift of c(t) phi((d - t) / se) / se.
    const double lo = std::max(shift - rho, d - 8 * se), hi = std::min(shift, d + 8 * se);
    if (hi > lo) {
      const int n = 400;
      const double h = (hi - lo) / n;
      double acc = 0;
      for (int i = 0; i < n; ++i) {
        const double t = lo + (i + 0.5) * h;
        const double u = (shift - t) / rho;  // depth inside, in radii
        const double c = std::sqrt(std::max(0.0, u * (2 - u)));
        const double z = (d - t) / se;
        acc += c * std::exp(-0.5 * z * z);
      }
      v += ramp * acc * h / (se * std::sqrt(2 * kPi));
    }
  }
  if (clip) v = std::clamp(v, 0.0, 255.0);
  return v;
}

}  // namespace

EdgeBound edge_bound(const EdgeBoundSpec& s) {
  const double contrast = s.sphere_level - s.background;
  const bool shaded = s.ambient < 1;
  const double rho = s.rho_px;
  const double se = std::sqrt(s.blur_sigma_px * s.blur_sigma_px + 1.0 / 12.0);
  double reach_in = s.reach_in_px, reach_out = s.reach_out_px;
  if (reach_in <= 0 || reach_out <= 0) {
    if (shaded) {
      reach_in = std::min(std::clamp(0.4 * rho, 6.0, 24.0), 0.6 * rho);
      reach_out = std::min(std::max(9.0 + 0.08 * rho, 4.0), reach_in);
    } else {
      reach_in = reach_out = std::max(6.0, 4 * se);
      reach_in = std::min(reach_in, rho);
    }
  }
  const Theta th{0.0, s.blur_sigma_px, s.background, contrast * (shaded ? s.ambient : 1.0),
                 shaded ? contrast * (1 - s.ambient) : 0.0};
  // Free parameters: a flat step's grey levels are measured on thousands of
  // flat pixels (background, sphere interior), so only the shift and the blur
  // are free; left free inside a +-6 px band, the levels would take ~25 % of
  // the information (tools/accuracy-report/profile_crb.py prints both). The
  // shaded profile keeps all five free, as the profile refinement fits them.
  const int k_free = shaded ? 5 : 2;
  const double dd = 0.05;
  Eigen::MatrixXd fisher = Eigen::MatrixXd::Zero(k_free, k_free);
  Eigen::VectorXd j(k_free);
  for (double d = -reach_in + dd / 2; d < reach_out; d += dd) {
    const double pixels = 2 * kPi * (rho + d) * dd;  // pixels at this distance, all round
    if (pixels <= 0) continue;
    // A pixel whose mean is clipped carries (almost) no information.
    const double mean = profile(th, d, rho, false);
    if (mean >= 255 || mean <= 0) continue;
    for (int k = 0; k < k_free; ++k) {
      const double h = 1e-4 * std::max(1.0, std::abs(th[static_cast<std::size_t>(k)]));
      Theta up = th, dn = th;
      up[static_cast<std::size_t>(k)] += h;
      dn[static_cast<std::size_t>(k)] -= h;
      j[k] = (profile(up, d, rho, true) - profile(dn, d, rho, true)) / (2 * h);
    }
    fisher += pixels * j * j.transpose() / (s.noise * s.noise);
  }
  EdgeBound b;
  const Eigen::MatrixXd cov = fisher.inverse();
  b.sd_radius_px = std::sqrt(std::max(0.0, cov(0, 0)));
  if (!std::isfinite(b.sd_radius_px)) b.sd_radius_px = std::numeric_limits<double>::infinity();
  b.sd_centre_px = std::numbers::sqrt2 * b.sd_radius_px;
  if (s.hidden_share > 0) {
    // The shift's information is spread evenly round the rim; an edge
    // element at angle t moves by dcx cos t + dcy sin t + drho. Over the free
    // arc only, (cx, cy, rho) share that information unevenly.
    const double per_rad = 1.0 / (b.sd_radius_px * b.sd_radius_px) / (2 * kPi);
    const double half = kPi * (1 - std::clamp(s.hidden_share, 0.0, 0.95));
    Eigen::Matrix3d F = Eigen::Matrix3d::Zero();
    const int m = 720;
    for (int i = 0; i < m; ++i) {
      const double t = -half + (i + 0.5) * 2 * half / m;
      const Eigen::Vector3d g(std::cos(t), std::sin(t), 1.0);
      F += per_rad * (2 * half / m) * g * g.transpose();
    }
    const Eigen::Matrix3d C3 = F.inverse();
    b.sd_radius_px = std::sqrt(C3(2, 2));
    b.sd_centre_px = std::sqrt(0.5 * (C3(0, 0) + C3(1, 1)));
  }
  b.formula_sd_radius_px = s.noise / std::abs(contrast) * std::sqrt(se / (std::sqrt(kPi) * rho));
  return b;
}

SphereBound sphere_bound(const EdgeBoundSpec& spec, double range_mm, double focal_px) {
  SphereBound b;
  b.edge = edge_bound(spec);
  b.sd_range_mm = range_mm * b.edge.sd_radius_px / spec.rho_px;
  b.sd_lateral_mm = range_mm * b.edge.sd_centre_px / focal_px;  // RMS of the two lateral axes
  b.rms_3d_mm = std::sqrt(b.sd_range_mm * b.sd_range_mm + 2 * b.sd_lateral_mm * b.sd_lateral_mm);
  return b;
}

}  // namespace sphered::eval
