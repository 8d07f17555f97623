#pragma once
// Cramer-Rao bound on a sphere's silhouette size and centre, and on its 3D
// centre, from the edge profile the pixels hold: a blurred step (flat and
// backlit spheres) or a Lambert limb (shaded), Gaussian noise, optional
// clipping at 0 / 255 (saturation). Evaluation code (accuracy-report, tests):
// the bound a scene allows, put beside the error the pipeline makes.
// tools/accuracy-report/profile_crb.py checks it against the Fisher
// information of rendered 2D profiles. Pure functions; thread-safe.
namespace sphered::eval {

struct EdgeBoundSpec {
  double background = 20;     // grey level outside the silhouette
  double sphere_level = 200;  // grey level at the disc centre (backlit: below background); may exceed 255
  double ambient = 1;         // Lambert: fraction of the contrast left at the limb; 1 = flat step
  double noise = 2;           // Gaussian noise sd, grey levels
  double blur_sigma_px = 1;   // Gaussian PSF sd (the pixel's area adds 1/12 px^2)
  double rho_px = 100;        // image radius of the silhouette
  // Profile pixels used, px inside / outside the silhouette; <= 0 = automatic:
  // flat: 6 px or 4 blur widths each side; shaded: the pipeline's profile reach
  // (0.4 rho within [6, 24] px, at most 0.6 rho; outside min(9 + 0.08 rho, inside)).
  double reach_in_px = 0, reach_out_px = 0;
  // Partial occlusion: this share of the rim (one contiguous sector) holds no
  // information; the centre and the radius are then correlated.
  double hidden_share = 0;
};

struct EdgeBound {
  double sd_radius_px = 0;          // flat: shift and blur free (levels known); shaded: all five free
  double sd_centre_px = 0;          // RMS over the two image axes: sqrt(2) sd_radius for the whole rim
  double formula_sd_radius_px = 0;  // (s / C) sqrt(sigma_eff / (sqrt(pi) rho)), the unclipped flat step
};
EdgeBound edge_bound(const EdgeBoundSpec& spec);

struct SphereBound {
  EdgeBound edge;
  double sd_range_mm = 0;    // range * sd(rho) / rho
  double sd_lateral_mm = 0;  // per axis across the line of sight: range * sd(centre) / f
  double rms_3d_mm = 0;      // sqrt(range^2 + 2 lateral^2): RMS of the 3D error an efficient estimator makes
};
SphereBound sphere_bound(const EdgeBoundSpec& spec, double range_mm, double focal_px);

}  // namespace sphered::eval
