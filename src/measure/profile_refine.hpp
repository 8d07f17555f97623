#pragma once
// Stage 4b: silhouette refinement from the pooled radial grey-level profile.
//
// The Zernike operator places an edge where a (blurred) step would be. A shaded
// sphere is not a step: under Lambert-like lighting the level just inside the
// limb rises like sqrt(distance) (cos of the surface angle near a smooth limb),
// which pulls every edge point inward by a few tenths of a pixel - the same way
// all around, so the centre survives but the size (and with it the range) does
// not. This stage pools every band pixel of one sphere into one profile against
// its signed distance d to the fitted ellipse and fits
//     I(d) = bg + A * Phi(x) + B * sqrt(sigma) * g(x),   x = (shift - d) / sigma,
//     g(x) = integral_0^inf sqrt(t) c(t) phi(x - t) dt   (a blurred sqrt ramp),
// c(t) = sqrt(1 - u / (2 rho)) (u = sigma t) the rest of cos(surface angle)
// near the limb, expanded to four terms, 1 - u/(4 rho) - u^2/(32 rho^2) - ...,
// with every coefficient fixed by the image radius rho,
// with (bg, A, B) linear and (shift, sigma) found by Gauss-Newton; then grows the
// ellipse by `shift` (plus the sigma^2 / 2 rho bias a blurred convex edge has).
// A flat sphere gives B ~ 0 and a shift ~ 0: the stage only moves edges that are
// not steps. Pure; thread-safe (each thread with its own ProfileScratch).
#include <cstdint>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "measure/conic_fit.hpp"

namespace sphered {

// Distorted pixel -> undistorted pixel by bilinear interpolation in a table
// built once per camera (8 px grid, < 2e-3 px error for the paper's lens).
class UndistortTable {
 public:
  UndistortTable() = default;
  UndistortTable(const CameraModel& cam, cv::Size size, int step = 8);
  bool empty() const { return map_.empty(); }
  int step() const { return step_; }
  cv::Point2d operator()(double x, double y) const;
  // The n pixels (x0 + i, y), i < n, of one row inside one table cell
  // (x0 >= 0, y >= 0, x0 / step() == (x0 + n - 1) / step()): what operator()
  // gives them, from one corner lookup - the interpolation is linear along a
  // row within a cell.
  void row_in_cell(int x0, int y, int n, cv::Point2d* out) const;

 private:
  cv::Mat map_;  // CV_64FC2, undistorted px at grid nodes
  int step_ = 8;
  double inv_step_ = 1.0 / 8;
  bool identity_ = true;
};

struct ProfileFit {
  bool ok = false;
  double shift_px = 0;                        // silhouette minus fitted ellipse, + = outward (undistorted px)
  double sigma_px = 0;                        // fitted edge blur
  double step = 0, ramp = 0, background = 0;  // A, B, bg
  double rms = 0;                             // grey levels
  int samples = 0;
  int bins = 0;  // profile bins fitted
  // 1 sigma of the growth apply_profile_shift applies at weight 1 (shift_px +
  // sigma_px^2 / (2 rho)), from the fit's covariance over its bins (pooled
  // pixels, residual variance with the five parameters' degrees of freedom);
  // 0 when it cannot be formed. The size of a shaded sphere is this fit's.
  double grow_sd_px = 0;
  // The look decision by model selection. limb_z: sqrt of the F statistic of
  // the limb term (the residual sum of squares of the plain blurred step
  // minus the limb model's, over the limb model's residual variance; ~|N(0,1)|
  // on a step). weight: how much of the profile's correction applies, 0 on a
  // step (the Zernike estimate is already unbiased there and more precise
  // than the profile's), 1 on a shaded limb: the limb model must be
  // significant (limb_z from kLimbZFlat to kLimbZShaded blends 0 -> 1) and
  // its photometry plausible (a ramp rising into the sphere by at most
  // kMaxRampRise steps over half the image radius), else 0. The F test
  // measures the improvement against the limb model's own misfit, so what
  // neither model describes (a highlight, vignetting, a gradient, a speck:
  // mostly averaged out by pooling all round) does not count as a limb.
  // The plain blurred step's own fit (with the look test): shift and width.
  double step_shift_px = 0, step_sigma_px = 0;
  // The plain step's levels (its background and the far side of the step):
  // for a clipped sphere the unclipped level the step extrapolates to, which
  // tells a step cut beyond the headroom (the Zernike edge moves toward the
  // dark side, and the censored fit is then an extrapolation) from one that
  // only touches 255.
  double step_level_out = 0, step_level_in = 0;
  bool step_ok = false;
  // The plain step is the blurred disc's exact profile (its sigma^2 / (2 rho)
  // blur bias and the higher terms are in the model): its growth is
  // step_shift_px. Its 1 sigma, as grow_sd_px for the limb model (four
  // parameters); 0 when it cannot be formed.
  double step_grow_sd_px = 0;
  double limb_z = 0;
  double weight = 0;
  // Directions (of 72) the direction screen left out of a wide fit: what
  // stood out from the radial profile there (a highlight) and its skirt.
  int screened_dirs = 0;
  // Bins (of the pooled profile) more than the trimmed share of whose pixels
  // are at 255: a sphere clipped inside its limb (a Lambert limb at 52 % of a
  // sphere at 320 reaches 255 some 14 px inside an 85 px rim), which the band
  // alone (pipeline.cpp, edge_clipped) does not see.
  int white_bins = 0;
  static constexpr double kLimbZFlat = 8.0, kLimbZShaded = 16.0;
  static constexpr double kMaxRampRise = 10.0;
  bool shaded() const;  // weight >= 0.5 (the look carried while tracking)
  // The limb model's growth of a silhouette of image radius rho at weight 1:
  // the fitted shift plus the convex-blur bias sigma^2 / (2 rho) (a blurred
  // convex edge reads that much inside its true position).
  double limb_growth_px(double rho) const { return shift_px + sigma_px * sigma_px / (2 * rho); }
};

// One 0.1 px bin of the pooled profile: mean signed distance d, summarised
// grey level i, pixel count w and its square root sw (the fit's row weight).
struct ProfileBin {
  double d = 0, i = 0, w = 0;
  double sw = 0;
};

// The profile fit's reusable buffers (the scratch-buffer policy of
// zernike.hpp: caller-owned, one per thread; the Pipeline's BlobScratch holds
// one).
struct ProfileScratch {
  std::vector<ProfileBin> acc, bins, test_bins;
  std::vector<std::vector<std::uint8_t>> values;
  std::vector<std::vector<std::uint8_t>> dirs;  // each value's direction (the direction screen)
  std::vector<double> cell_sum, cell_n, dir_excess, level;
  std::vector<double> counts;
};

// band: distorted pixel coordinates in `gray` (the impulse-cleaned image the
// edges came from, offset by `origin`); `ellipse` in undistorted px.
ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, std::span<const cv::Point> band,
                                  const Ellipse& ellipse, const UndistortTable& undistort);

// The same over every pixel of `region` (image coordinates) from reach_in_px
// inside to reach_out_px outside the ellipse: more samples, for the second
// pass on shaded spheres. The two differ because the interior carries the limb
// ramp (the size information) while the outside is flat background after a
// few blur widths - and may be cut short by the region.
ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, cv::Rect region, const Ellipse& ellipse,
                                  const UndistortTable& undistort, double reach_in_px, double reach_out_px);
// The same two with the caller's scratch (no allocation once it has grown).
ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, std::span<const cv::Point> band,
                                  const Ellipse& ellipse, const UndistortTable& undistort, ProfileScratch& scratch);
// decide_look: also the look test (limb_z, weight; interquartile bins, so
// that what covers part of the circumference - a highlight, a speck - does
// not decide it); false leaves them 0 (a tracked sphere's look is known).
// censor: for a saturated sphere (or background), the bins in which the
// clipped pixels (0 or 255) are more than the trimmed share are left out, so
// the fit sees only the unclipped part of the edge profile.
// skip_dirs: when not empty, n flags over the directions about the ellipse's
// centre (flag k covers angles [-pi + 2 pi k / n, -pi + 2 pi (k + 1) / n));
// the pixels of a flagged direction are left out (an occluder's).
ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, cv::Rect region, const Ellipse& ellipse,
                                  const UndistortTable& undistort, double reach_in_px, double reach_out_px,
                                  ProfileScratch& scratch, bool decide_look = true, bool censor = false,
                                  std::span<const std::uint8_t> skip_dirs = {});

// Builds the process-wide profile tables (a few ms, once) so the first frame
// does not pay for them; called by the Pipeline constructor.
void warm_up_profile_tables();

// The ellipse grown by weight x (the fit's shift + the convex-blur bias);
// unchanged on a step (weight 0).
Ellipse apply_profile_shift(const Ellipse& e, const ProfileFit& f);
// The same with the given share (0..1) of the correction (the look's weight
// decided on another fit of the same sphere).
Ellipse apply_profile_shift(const Ellipse& e, const ProfileFit& f, double weight);
// The ellipse grown by the plain step fit's shift (the blurred disc's model):
// the size of a saturated flat sphere, whose clipped edge moves the Zernike
// estimate toward the dark side (by ~0.55 sigma when the step is 1.7x the
// headroom to 255).
Ellipse apply_step_shift(const Ellipse& e, const ProfileFit& f);

}  // namespace sphered
