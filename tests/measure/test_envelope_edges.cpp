// The edge side of the operating envelope (issue #11): defocus, contrast,
// noise, image radius, looks and nuisances, one 28 mm sphere per frame at a
// seeded place anywhere in the paper camera's field of view. Every sphere must
// be found, valid, and within 4x the Cramer-Rao bound of its scene (never
// required below 0.02 mm), on the cold frame and on the tracked one.
//
// The bound (flat edge, blurred step of contrast C, noise s, blur sigma,
// image radius rho):  sd(rho) ~ (s / C) sqrt(sigma_eff / (sqrt(pi) rho)),
// sigma_eff^2 = sigma^2 + 1/12; the range error is |X| sd(rho) / rho and
// dominates the 3D error. For a shaded sphere C is the step left at the limb
// (ambient x contrast), for a saturated one the step to 255, under a light
// field the contrast the field leaves at the sphere.
// The truth is used only to score; every scene is generated from the seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"

using namespace sphered;

namespace {

struct Case {
  const char* family = "";
  sim::Look look = sim::Look::bright;
  double blur = 1.0;      // PSF sigma, px
  double contrast = 180;  // |sphere - background|, before clipping
  double dark = 20;       // the darker level
  double noise = 2;       // Gaussian sigma, grey levels
  double rho = 80;        // nominal image radius, px
  double ambient = 0.35;  // lambert
  sim::NuisanceSpec nuisance{};
  std::uint64_t seed = 1;  // place and noise
  bool profile_refine = true;
  DefocusMethod defocus = DefocusMethod::windows;
  // Measured outside the bound today (docs/measurement.md lists them): run and
  // printed, not asserted.
  bool known_outside = false;
  // Not measurable as valid: the sphere must be found and reported invalid with
  // a reason holding this text (a wrong number reported valid is the worst failure).
  const char* expect_invalid = nullptr;
};

struct CaseResult {
  bool found = false, valid = false;
  std::string reason;
  double rho = 0, bound_mm = 0, tol_mm = 0;
  double err_cold = 1e9, err_tracked = 1e9;
  double width_px = 0;
};

// A place for the sphere from the seed: anywhere from the centre to the
// corners, wholly inside the frame with room for the blur.
sim::SceneSpec scene_of(const Case& c, double* range_mm) {
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.size = {2592, 1944};
  s.look = c.look;
  s.background = c.dark;  // backlit: the renderer draws the frame at foreground, the sphere at background
  s.foreground = c.dark + c.contrast;
  s.lambert_ambient = c.ambient;
  s.blur_sigma_px = c.blur;
  s.noise.gaussian_sigma = c.noise;
  s.noise.seed = c.seed * 7919 + 17;
  s.nuisance = c.nuisance;
  std::mt19937_64 rng(c.seed);
  std::uniform_real_distribution<double> U(0, 1);
  const double margin = 1.35 * c.rho + 4 * c.blur + 14;
  const double f = std::sqrt(U(rng));  // uniform over the area
  const double ang = 2 * M_PI * U(rng);
  const double cx = 1296, cy = 972;
  double px = cx + f * 1296 * std::cos(ang), py = cy + f * 972 * std::sin(ang);
  px = std::clamp(px, margin, 2591 - margin);
  py = std::clamp(py, margin, 1943 - margin);
  const cv::Point2d n = s.camera.undistort_to_normalized({px, py});
  const double z = s.camera.fx * 14.0 / c.rho / std::sqrt(1 + n.x * n.x + n.y * n.y);
  s.spheres = {{{n.x * z, n.y * z, z}, 14.0}};
  *range_mm = z * std::sqrt(1 + n.x * n.x + n.y * n.y);
  return s;
}

double gain_at(const sim::NuisanceSpec& nz, cv::Point2d p, cv::Size size) {
  const double hw = 0.5 * size.width, hh = 0.5 * size.height;
  const double r2 = ((p.x - hw) * (p.x - hw) + (p.y - hh) * (p.y - hh)) / (hw * hw + hh * hh);
  return (1 - (1 - nz.vignetting_corner) * r2) *
         (1 + nz.gradient_x * (p.x / size.width - 0.5) + nz.gradient_y * (p.y / size.height - 0.5));
}

CaseResult run_case(const Case& c) {
  double range = 0;
  const sim::SceneSpec scene = scene_of(c, &range);
  const sim::RenderedFrame r = sim::render_spheres(scene);
  const sim::SphereTruth& t = r.truth[0];
  CaseResult out;
  out.rho = 0.5 * (t.ellipse_undistorted.a + t.ellipse_undistorted.b);
  const double gain = gain_at(c.nuisance, t.projected_center_distorted_px, scene.size);
  double step = c.contrast;
  if (c.look != sim::Look::backlit) step = std::min(c.dark + c.contrast, 255.0) - c.dark;
  if (c.look == sim::Look::lambert) step *= c.ambient;
  step *= gain;
  const double sig_eff = std::sqrt(c.blur * c.blur + 1.0 / 12);
  const double sd_rho = (c.noise / step) * std::sqrt(sig_eff / (std::sqrt(M_PI) * out.rho));
  out.bound_mm = range * sd_rho / out.rho;
  out.tol_mm = std::max(4 * out.bound_mm, 0.02);

  PipelineParams p;
  p.radius_mm = 14;
  p.profile_refine = c.profile_refine;
  p.defocus = c.defocus;
  // This checks the measurement against the bound; sphere.max_sigma_mm, the
  // user's tolerance that turns 12 px spheres (sigma > 1 mm) invalid by
  // default, has its own tests (tests/eval/test_envelope.cpp).
  p.max_sigma_mm = 1e3;
  Pipeline pipe(scene.camera, p);
  Frame f;
  f.image = r.image;
  for (int k = 0; k < 2; ++k) {
    f.meta.sequence = static_cast<std::uint64_t>(k);
    const Measurement m = pipe.measure(f);
    const SphereResult* best = nullptr;
    for (const SphereResult& s : m.spheres)
      if (!best || cv::norm(s.center_px - t.projected_center_px) < cv::norm(best->center_px - t.projected_center_px))
        best = &s;
    if (!best) {
      out.reason = "no sphere";
      return out;
    }
    out.found = true;
    if (!best->valid) {
      out.reason = best->reason;
      return out;
    }
    out.width_px = best->edge_width_px;
    (k == 0 ? out.err_cold : out.err_tracked) = cv::norm(best->position_mm - t.center_mm);
  }
  out.valid = true;
  return out;
}

const char* look_name(sim::Look l) { return sim::to_string(l); }

// Runs every case, prints one line each and a summary per family, and checks
// them. Returns the worst error / tolerance ratio.
void check_cases(const std::vector<Case>& cases) {
  for (const Case& c : cases) {
    const CaseResult r = run_case(c);
    std::printf("  %-10s %-8s blur %.1f C %5.0f s %4.1f rho %6.1f  bound %.4f  cold %.4f tracked %.4f  %s\n", c.family,
                look_name(c.look), c.blur, c.contrast, c.noise, r.rho, r.bound_mm, r.err_cold, r.err_tracked,
                r.valid ? "" : r.reason.c_str());
    SCOPED_TRACE(std::string(c.family) + " " + look_name(c.look) + " blur " + std::to_string(c.blur) + " contrast " +
                 std::to_string(c.contrast) + " noise " + std::to_string(c.noise) + " rho " + std::to_string(r.rho) +
                 " seed " + std::to_string(c.seed));
    if (c.expect_invalid) {
      EXPECT_TRUE(r.found) << r.reason;
      EXPECT_FALSE(r.valid) << "reported valid, error cold " << r.err_cold << " mm";
      EXPECT_NE(r.reason.find(c.expect_invalid), std::string::npos) << r.reason;
      continue;
    }
    if (c.known_outside) {
      std::printf("    (known outside the bound: tolerance %.4f mm)\n", r.tol_mm);
      continue;
    }
    EXPECT_TRUE(r.valid) << r.reason;
    EXPECT_LE(r.err_cold, r.tol_mm) << "bound " << r.bound_mm;
    EXPECT_LE(r.err_tracked, r.tol_mm) << "bound " << r.bound_mm;
  }
}

}  // namespace

TEST(EnvelopeEdges, DefocusFlatAndBacklit) {
  std::vector<Case> cases;
  std::uint64_t seed = 100;
  for (double blur : {0.5, 1.5, 2.0, 2.8, 3.6, 4.0})
    for (sim::Look look : {sim::Look::bright, sim::Look::backlit}) {
      Case c;
      c.family = "defocus";
      c.look = look;
      c.blur = blur;
      c.rho = 70;
      c.seed = ++seed;
      cases.push_back(c);
    }
  check_cases(cases);
}

TEST(EnvelopeEdges, DefocusShaded) {
  std::vector<Case> cases;
  std::uint64_t seed = 200;
  for (double blur : {0.5, 1.5, 2.4, 3.2, 4.0}) {
    Case c;
    c.family = "defocus";
    c.look = sim::Look::lambert;
    c.blur = blur;
    c.rho = 90;
    c.ambient = 0.2 + 0.1 * static_cast<double>(seed % 5);
    c.known_outside = blur >= 4.0;  // 0.050 mm against 0.043
    c.seed = ++seed;
    cases.push_back(c);
  }
  check_cases(cases);
}

TEST(EnvelopeEdges, ContrastAndSaturation) {
  std::vector<Case> cases;
  std::uint64_t seed = 300;
  // 225 / 232: the sphere's level (245 / 252) on either side of the level at
  // which the pipeline treats it as clipped (250).
  for (double contrast : {10.0, 25.0, 50.0, 120.0, 225.0, 232.0, 235.0, 280.0, 400.0})
    for (sim::Look look : {sim::Look::bright, sim::Look::backlit}) {
      if (look == sim::Look::backlit && contrast > 235) continue;
      Case c;
      c.family = "contrast";
      c.look = look;
      c.contrast = contrast;
      c.noise = contrast <= 25 ? 1.5 : 3;
      c.rho = 60;
      c.seed = ++seed;
      // Clipped beyond the headroom (steps 1.2 and 1.7 x 235) were 0.08 and
      // 0.29 mm off against 0.042 / 0.044, with clean residuals: reported
      // invalid now (the censored step extrapolates to 298 / 430 > 262; at
      // 232 / 235 it reads 252 / 255). Backlit contrast 50 at noise 3: 0.24 mm
      // against 0.195.
      if (contrast > 235) c.expect_invalid = "saturated";
      c.known_outside = look == sim::Look::backlit && contrast == 50.0;
      cases.push_back(c);
    }
  check_cases(cases);
}

TEST(EnvelopeEdges, Noise) {
  std::vector<Case> cases;
  std::uint64_t seed = 400;
  for (double noise : {1.0, 4.0, 6.0, 8.0, 10.0})
    for (sim::Look look : {sim::Look::bright, sim::Look::backlit}) {
      Case c;
      c.family = "noise";
      c.look = look;
      c.noise = noise;
      c.contrast = 120;
      c.rho = 60;
      c.seed = ++seed;
      cases.push_back(c);
    }
  check_cases(cases);
}

// From 10 px up. Below ~12 px the edge operator's curvature model ends and the
// size is the profile fit's (tests/eval/test_envelope.cpp,
// Uncertainty.SmallImagesSizedByTheirProfileHonest, for its sigma).
TEST(EnvelopeEdges, ImageRadius) {
  std::vector<Case> cases;
  std::uint64_t seed = 500;
  for (double rho : {10.0, 11.0, 12.0, 13.0, 14.0, 19.0, 30.0, 150.0, 280.0, 400.0})
    for (sim::Look look : {sim::Look::bright, sim::Look::lambert}) {
      Case c;
      c.family = "radius";
      c.look = look;
      c.rho = rho;
      c.seed = ++seed;
      c.known_outside = rho == 30.0 && look == sim::Look::bright;  // 0.188 mm against 0.183
      cases.push_back(c);
    }
  check_cases(cases);
}

TEST(EnvelopeEdges, FlatSpheresUnderNuisances) {
  std::vector<Case> cases;
  std::uint64_t seed = 600;
  for (int k = 0; k < 8; ++k) {
    Case c;
    c.family = "nuisance";
    c.contrast = k % 2 ? 50 : 180;
    c.noise = k % 4 < 2 ? 2 : 6;
    c.rho = 50 + 15 * k;
    c.nuisance.highlight_level = 255;
    c.nuisance.vignetting_corner = 0.35;
    c.nuisance.gradient_x = 0.3;
    c.nuisance.gradient_y = -0.2;
    if (k >= 4) {
      c.nuisance.dust_radius_px = 3;
      c.nuisance.dust_angle_deg = 45.0 * k;
    }
    // Contrast 50 at the frame corner under 35 % vignetting: the cold
    // search's global threshold does not find the sphere.
    c.known_outside = k == 1;
    c.seed = ++seed;
    cases.push_back(c);
  }
  check_cases(cases);
}

// The window pair hands over from 7x7 / 9x9 to 11x11 / 13x13 at an effective
// width of 0.48 x 3.5 px (blur ~1.63 px): on both sides and at the hand-over
// itself the answer is accurate, and the plain 7x7 / 9x9 operator agrees with
// it where both work.
TEST(EnvelopeEdges, WindowHandOver) {
  std::vector<Case> cases;
  std::uint64_t seed = 700;
  for (double blur : {1.45, 1.55, 1.6, 1.63, 1.66, 1.7, 1.8})
    for (DefocusMethod m : {DefocusMethod::windows, DefocusMethod::none}) {
      if (m == DefocusMethod::none && blur > 1.63) continue;
      Case c;
      c.family = m == DefocusMethod::none ? "handover0" : "handover";
      c.blur = blur;
      c.rho = 75;
      c.defocus = m;
      c.seed = m == DefocusMethod::none ? seed : ++seed;  // the same frame for both
      cases.push_back(c);
    }
  check_cases(cases);
}

// The look decision's threshold: from flat (ambient 1) through barely shaded
// to clearly shaded, at two noise levels. Wherever the decision falls (and in
// the blend between), the sphere is measured within its bound.
TEST(EnvelopeEdges, LookDecisionThreshold) {
  std::vector<Case> cases;
  std::uint64_t seed = 800;
  for (double noise : {2.0, 6.0})
    for (double ambient : {1.0, 0.97, 0.93, 0.88, 0.8, 0.7, 0.6}) {
      Case c;
      c.family = "look";
      c.look = sim::Look::lambert;
      c.ambient = ambient;
      c.noise = noise;
      c.contrast = 150;
      c.rho = 80;
      c.seed = ++seed;
      cases.push_back(c);
    }
  check_cases(cases);
}
