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
// not steps. Pure; thread-safe.
#include <span>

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
  double shift_px = 0;   // silhouette minus fitted ellipse, + = outward (undistorted px)
  double sigma_px = 0;   // fitted edge blur
  double step = 0, ramp = 0, background = 0;  // A, B, bg
  double rms = 0;        // grey levels
  int samples = 0;
  // The edge is shaded (not a step) when the ramp rises by more than
  // kShadedRampRatio of the step over the first 3 px inside the limb. Only then
  // is the ellipse moved: on a plain step the Zernike estimate is already
  // unbiased and more precise than the profile's.
  static constexpr double kShadedRampRatio = 0.1;
  bool shaded() const;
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

// Builds the process-wide profile tables (a few ms, once) so the first frame
// does not pay for them; called by the Pipeline constructor.
void warm_up_profile_tables();

// The ellipse grown by the fit's shift (and the convex-blur bias) when the
// edge is shaded; unchanged otherwise.
Ellipse apply_profile_shift(const Ellipse& e, const ProfileFit& f);

}  // namespace sphered
