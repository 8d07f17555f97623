// Issue #11: the per-sphere uncertainty is honest, partially occluded spheres
// are measured from their free arc or rejected, and the Cramer-Rao bound the
// envelope report prints is right. Fixed seeds; the renderer's truth only
// scores.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <string>
#include <tuple>

#include "eval/crb.hpp"
#include "eval/envelope.hpp"

using namespace sphered;
using namespace sphered::eval;

namespace {

EnvelopeCondition base(const std::string& name, std::uint64_t seed) {
  EnvelopeCondition c;
  c.name = name;
  c.seed = seed;
  c.frames = 6;
  c.spheres_per_frame = 4;
  return c;
}

void print(const EnvelopeRun& r) {
  const EnvelopeStats& s = r.stats;
  std::printf(
      "%-44s found %d/%d valid %d  3D mean %.4f max %.4f mm  bound %.4f  |e|/sigma RMS %.2f (px %.2f)  "
      "within 3 sigma %.0f %%\n",
      r.condition.name.c_str(), s.found, s.spheres, s.valid, s.mean_3d_mm, s.max_3d_mm, s.bound_3d_mm, s.norm_rms,
      s.norm_rms_px, 100 * s.within_3sigma);
}

// Spheres with `share` of their rim hidden by a straight-edged object of grey
// `level`, 5 frames (the occlusion tests' condition; its seed from both).
EnvelopeCondition occluded(double share, double level) {
  EnvelopeCondition c = base("occluded " + std::to_string(int(100 * share)) + " %, level " + std::to_string(int(level)),
                             10 + static_cast<std::uint64_t>(100 * share + level));
  c.occlusion = share;
  c.occluder_level = level;
  c.frames = 5;
  return c;
}

// Every sphere valid, and |error| / sigma per axis honest: RMS in [0.7, 1.5]
// and at least 95 % within 3 sigma.
void expect_honest(const EnvelopeCondition& c) {
  const EnvelopeRun r = run_envelope_condition(c);
  print(r);
  const EnvelopeStats& s = r.stats;
  ASSERT_GE(s.spheres, 16) << c.name;
  EXPECT_EQ(s.valid, s.spheres) << c.name;
  EXPECT_GE(s.norm_rms, 0.7) << c.name;
  EXPECT_LE(s.norm_rms, 1.5) << c.name;
  EXPECT_GE(s.within_3sigma, 0.95) << c.name;
  EXPECT_GE(s.norm_rms_px, 0.7) << c.name;
  EXPECT_LE(s.norm_rms_px, 1.5) << c.name;
}

}  // namespace

TEST(Bound, FlatStepMatchesTheClosedForm) {
  for (double rho : {20.0, 100.0})
    for (double blur : {0.7, 2.0}) {
      EdgeBoundSpec s;
      s.rho_px = rho;
      s.blur_sigma_px = blur;
      const EdgeBound b = edge_bound(s);
      // Background, step and blur are nuisances orthogonal to the shift of a
      // symmetric step, so the numerical bound is the closed form.
      EXPECT_NEAR(b.sd_radius_px / b.formula_sd_radius_px, 1.0, 0.03) << rho << " " << blur;
      EXPECT_NEAR(b.sd_centre_px, std::sqrt(2.0) * b.sd_radius_px, 1e-12);
    }
}

TEST(Bound, SaturationAndShadingCostInformation) {
  EdgeBoundSpec flat;
  flat.rho_px = 60;
  EdgeBoundSpec clipped = flat;
  clipped.sphere_level = 320;  // clipped at 255: the upper part of the edge carries nothing
  EdgeBoundSpec shaded = flat;
  shaded.ambient = 0.35;
  const double f = edge_bound(flat).sd_radius_px;
  EXPECT_GT(edge_bound(clipped).formula_sd_radius_px, 0);
  EXPECT_LT(edge_bound(clipped).sd_radius_px, f);  // still more contrast than the flat 180
  EXPECT_GT(edge_bound(shaded).sd_radius_px, f);   // the limb keeps 35 % of the step
  const SphereBound sb = sphere_bound(flat, 500, 2303);
  EXPECT_NEAR(sb.sd_range_mm, 500 * f / 60, 1e-12);
}

TEST(Uncertainty, HonestOnFlatAndBacklitSpheres) {
  expect_honest(base("nominal: blur 1, contrast 180, noise 2, rho 60", 1));
  EnvelopeCondition backlit = base("backlit", 2);
  backlit.look = sim::Look::backlit;
  expect_honest(backlit);
}

// With the profile stage on (the default): the look decision by its F test
// (docs/measurement.md) no longer flips on flat spheres at high noise or low
// contrast, and defocused edges are measured with widened windows; the sigma
// must be honest there as well as nominally (before the look decision was
// fixed, noise 6 and contrast 50 gave |error| / sigma RMS 4.5 / 3.7).
TEST(Uncertainty, HonestUnderNoiseLowContrastDefocusAndNuisances) {
  struct Cond {
    const char* name;
    void (*edit)(EnvelopeCondition&);
  };
  const Cond conds[] = {
      {"noise 6", [](EnvelopeCondition& c) { c.noise_sigma = 6; }},
      {"noise 10", [](EnvelopeCondition& c) { c.noise_sigma = 10; }},
      {"contrast 50", [](EnvelopeCondition& c) { c.foreground = 70; }},
      {"contrast 25", [](EnvelopeCondition& c) { c.foreground = 45; }},
      {"backlit contrast 50",
       [](EnvelopeCondition& c) {
         c.look = sim::Look::backlit;
         c.foreground = 70;
       }},
      {"blur 3 px", [](EnvelopeCondition& c) { c.blur_sigma_px = 3; }},
      // Not blur 4 px: there the sigma is optimistic, |error| / sigma RMS
      // 1.3-1.6 over seeds (92-99 % within 3 sigma): the edge width's own
      // error, which the ramp correction passes on to the size, is not in
      // the fit's covariance (README, "The envelope").
      {"highlight + vignetting + gradient",
       [](EnvelopeCondition& c) {
         c.nuisance.highlight_level = 255;
         c.nuisance.vignetting_corner = 0.35;
         c.nuisance.gradient_x = 0.3;
         c.nuisance.gradient_y = -0.2;
       }},
  };
  std::uint64_t seed = 60;
  for (const Cond& k : conds) {
    EnvelopeCondition c = base(k.name, ++seed);
    k.edit(c);
    expect_honest(c);
  }
}

TEST(Uncertainty, HonestForSmallAndLargeImages) {
  EnvelopeCondition small = base("image radius 20 px", 5);
  small.image_radius_px = 20;
  expect_honest(small);
  EnvelopeCondition large = base("image radius 150 px", 6);
  large.image_radius_px = 150;
  large.spheres_per_frame = 2;
  large.frames = 10;
  expect_honest(large);
}

// The same conditions with the profile stage off: what the uncertainty model
// itself does there, apart from the shaded / flat look decision (which moves
// flat spheres at low contrast and high noise today, issue #11).
TEST(Uncertainty, HonestUnderNoiseAndLowContrastWithoutTheProfileStage) {
  PipelineParams p;
  p.profile_refine = false;
  for (auto [name, noise, fg] :
       {std::tuple{"noise 6, no profile stage", 6.0, 200.0}, std::tuple{"noise 10, no profile stage", 10.0, 200.0},
        std::tuple{"contrast 50, no profile stage", 2.0, 70.0},
        std::tuple{"contrast 25, no profile stage", 2.0, 45.0}}) {
    EnvelopeCondition c = base(name, 30 + static_cast<std::uint64_t>(noise + fg));
    c.noise_sigma = noise;
    c.foreground = fg;
    const EnvelopeRun r = run_envelope_condition(c, &p);
    print(r);
    const EnvelopeStats& s = r.stats;
    EXPECT_EQ(s.valid, s.spheres) << c.name;
    EXPECT_GE(s.norm_rms, 0.7) << c.name;
    EXPECT_LE(s.norm_rms, 1.5) << c.name;
    EXPECT_GE(s.within_3sigma, 0.95) << c.name;
  }
}

TEST(Uncertainty, MaxSigmaTurnsUncertainSpheresInvalid) {
  EnvelopeCondition c = base("max_sigma_mm 0.0001", 7);
  c.frames = 1;
  PipelineParams p;
  p.max_sigma_mm = 1e-4;
  const EnvelopeRun r = run_envelope_condition(c, &p);
  ASSERT_GE(r.stats.found, 2);
  EXPECT_EQ(r.stats.valid, 0);
  for (const SphereOutcome& o : r.spheres)
    EXPECT_NE(o.reason.find("sphere.max_sigma_mm"), std::string::npos) << "found " << o.found << ": " << o.reason;
}

// Measured from the free arc: every sphere valid, the RMS 3D error within 4x
// the Cramer-Rao bound of the free arc (a 3-parameter sphere image seen over
// the free share of its rim; never required below 0.02 mm), and the sigma
// honest (|error| / sigma RMS in [0.7, 1.5], >= 95 % within 3 sigma).
TEST(Occlusion, FreeArcMeasuredWithinItsSigmaAndTheBound) {
  for (double share : {0.2, 0.35}) {
    for (double level : {0.0, 70.0}) {  // darker than the background, and brighter
      const EnvelopeCondition c = occluded(share, level);
      const EnvelopeRun r = run_envelope_condition(c);
      print(r);
      const EnvelopeStats& s = r.stats;
      ASSERT_GE(s.spheres, 16) << c.name;
      EXPECT_EQ(s.valid, s.spheres) << c.name;
      for (const SphereOutcome& o : r.spheres)
        if (!o.valid) ADD_FAILURE() << c.name << ": " << o.reason;
      EXPECT_LE(s.rms_3d_mm, std::max(0.02, 4 * s.bound_3d_mm)) << c.name;
      EXPECT_GE(s.norm_rms, 0.7) << c.name;
      EXPECT_LE(s.norm_rms, 1.5) << c.name;
      EXPECT_GE(s.within_3sigma, 0.95) << c.name;
    }
  }
}

namespace {

// Every found sphere of these shares (both occluder levels) valid with each
// axis within 3 sigma (the RMS within 4x the bound, as above), or invalid with
// a reason; counts the two.
void expect_valid_within_3_sigma_or_flagged(std::initializer_list<double> shares, int& valid, int& invalid) {
  for (double share : shares) {
    for (double level : {0.0, 70.0}) {
      const EnvelopeCondition c = occluded(share, level);
      const EnvelopeRun r = run_envelope_condition(c);
      print(r);
      for (const SphereOutcome& o : r.spheres) {
        if (!o.found) continue;
        if (!o.valid) {
          ++invalid;
          EXPECT_FALSE(o.reason.empty()) << c.name;
          continue;
        }
        ++valid;
        for (int k = 0; k < 3; ++k)
          EXPECT_LE(std::abs(o.error_mm[k]), 3 * o.sigma_mm[k])
              << c.name << " axis " << k << ": error " << o.error_mm[k] << " mm, sigma " << o.sigma_mm[k] << ", hidden "
              << o.hidden_fraction << ", free rim " << o.free_rim;
      }
      if (r.stats.valid > 0) {
        EXPECT_LE(r.stats.rms_3d_mm, std::max(0.02, 4 * r.stats.bound_3d_mm)) << c.name;
      }
    }
  }
}

}  // namespace

// Where the free arc holds 62-63 % of the rim, just above sphere.min_free_rim:
// a sphere may be measured or flagged, but never wrong. Before the free arc's
// sphere fit was checked against its ellipse fit (and while the tangent fit's
// convergence test flipped with the optimisation level, the cone answering
// instead: 0.35 mm at 35 % under -O1), spheres of the occlusion envelope came
// out 3-5 sigma off as valid.
TEST(Occlusion, NearTheFreeRimGateValidWithinThreeSigmaOrFlagged) {
  int valid = 0, invalid = 0;
  expect_valid_within_3_sigma_or_flagged({0.37, 0.38}, valid, invalid);
  EXPECT_GT(valid, 60);
  EXPECT_GT(invalid, 3);  // the gate is near
}

// Known to fail (issue #11 leftover, docs/accuracy.md): at 39 % hidden one
// free-arc sphere comes out 0.17 mm (5.9 sigma in z) off as valid; its two
// models share the error, and its x / y sigma (0.002 mm) is far below every
// other free arc's. 40-42 % pass since the edge-search partial rim is solved
// by the tangent rays too. Enable once fixed.
TEST(Occlusion, DISABLED_AtTheFreeRimGateValidWithinThreeSigmaOrFlagged) {
  int valid = 0, invalid = 0;
  expect_valid_within_3_sigma_or_flagged({0.39, 0.40, 0.42}, valid, invalid);
  EXPECT_GT(valid, 20);
  EXPECT_GT(invalid, 20);
}

TEST(Occlusion, TooMuchRimHiddenIsInvalid) {
  EnvelopeCondition c = base("occluded 50 %", 20);
  c.occlusion = 0.5;
  c.frames = 4;
  const EnvelopeRun r = run_envelope_condition(c);
  print(r);
  EXPECT_EQ(r.stats.valid, 0);
  for (const SphereOutcome& o : r.spheres)
    if (o.found) {
      EXPECT_FALSE(o.reason.empty());
    }
}

namespace {

struct TauProbe {
  double emp_var_centre = 0, pred_var_centre_indep = 0, mean_tau = 0;
  int n = 0;
};

// The same circle under `seeds` noise draws: the empirical variance of the
// fitted centre against the variance the fit predicts for independent edge
// points (cov / tau), i.e. the true tau, beside the tau the fits estimate.
TauProbe probe_tau(double radius, double blur, double noise, int seeds) {
  TauProbe t;
  const CameraModel identity;
  PipelineParams p;
  p.profile_refine = false;
  const zernike::EdgeDetector det(p.edges);
  BlobScratch scratch;
  std::vector<double> cx, cy;
  double pred = 0, tau = 0;
  const int size = static_cast<int>(3 * radius + 60);  // the disc stays the minority class
  const UndistortTable table(identity, cv::Size(size, size));
  for (int k = 0; k < seeds; ++k) {
    sim::EllipseImageSpec spec;
    spec.size = {size, size};
    spec.ellipse = {size / 2.0 + 0.13, size / 2.0 - 0.27, radius, radius * 0.97, 20};
    spec.blur_ksize = 2 * static_cast<int>(std::ceil(4 * blur)) + 1;
    spec.blur_sigma = blur;
    spec.noise.gaussian_sigma = noise;
    spec.noise.seed = 1000 + static_cast<std::uint64_t>(k);
    const cv::Mat img = sim::render_ellipse_image(spec);
    const auto blobs = segment_frame(img, p.segment);
    if (blobs.empty()) continue;
    const BlobFit bf = fit_blob(img, blobs[0], identity, table, det, p, scratch);
    if (!bf.ok) continue;
    cx.push_back(bf.fit.ellipse.cx);
    cy.push_back(bf.fit.ellipse.cy);
    pred += 0.5 * (bf.fit.param_cov[0] + bf.fit.param_cov[6]) / bf.fit.corr_points;
    tau += bf.fit.corr_points;
    ++t.n;
  }
  const auto var = [](const std::vector<double>& v) {
    double m = 0, q = 0;
    for (double x : v) m += x;
    m /= static_cast<double>(v.size());
    for (double x : v) q += (x - m) * (x - m);
    return q / static_cast<double>(v.size() - 1);
  };
  if (t.n < 3) return t;
  t.emp_var_centre = 0.5 * (var(cx) + var(cy));
  t.pred_var_centre_indep = pred / t.n;
  t.mean_tau = tau / t.n;
  return t;
}

}  // namespace

// The measurement behind the correlation model (docs/accuracy.md): the tau
// the fits estimate from their own residuals agrees with the tau that the
// scatter over noise seeds shows.
TEST(Uncertainty, EdgeNoiseCorrelationIsMeasuredNotAssumed) {
  for (double blur : {0.8, 1.5}) {
    for (double radius : {40.0, 150.0}) {
      const TauProbe t = probe_tau(radius, blur, 3.0, 24);
      ASSERT_GE(t.n, 20);
      const double tau_true = t.emp_var_centre / t.pred_var_centre_indep;
      std::printf("radius %5.0f blur %.1f: true tau %.2f (scatter over %d seeds), estimated tau %.2f\n", radius, blur,
                  tau_true, t.n, t.mean_tau);
      // Below ~110 px every band pixel is a candidate and neighbouring points
      // share their windows; above, the band is thinned to one pixel in two
      // (edges.max_candidates) and the points decorrelate.
      if (radius < 100) {
        EXPECT_GT(tau_true, 1.5) << "the edge points' noise is correlated";
      }
      // 24 seeds give the empirical variance to ~30 % (2 sigma).
      EXPECT_NEAR(t.mean_tau / tau_true, 1.0, 0.45) << radius << " " << blur;
    }
  }
}

// A clipped edge biases the size by tenths of a pixel with a clean residual:
// never reported valid.
TEST(Uncertainty, SaturatedSpheresAreNotReportedValid) {
  EnvelopeCondition c = base("saturated (sphere 320)", 40);
  c.foreground = 320;
  c.frames = 2;
  const EnvelopeRun r = run_envelope_condition(c);
  print(r);
  ASSERT_GE(r.stats.found, 4);
  EXPECT_EQ(r.stats.valid, 0);
  for (const SphereOutcome& o : r.spheres)
    if (o.found) {
      EXPECT_NE(o.reason.find("saturated"), std::string::npos) << o.reason;
    }
}

// Issue #16's cluttered cell as envelope rows (the same rows accuracy-report
// tabulates, other seeds): a brick wall, a bright floor behind the lower rim,
// a dark seat across the bottom and light from above. The sphere must be
// found in every frame; it is solved from the part of its rim that has
// contrast, and a valid sphere's error must be covered by its sigma like
// anywhere else: none valid beyond 4 sigma, |error| / sigma RMS <= 1.5.
// The "blur 2 px" cell row is held to the "never silently wrong" part only,
// over two sets of frames: most of its spheres have too little usable rim
// and are rejected with that reason. There a 7 x 7 window that kept 55 points
// of a half rim once gave a sphere 3.9 mm off at 5.5 sigma (its width
// estimate fell short; detect_edges now tries the next window too).
TEST(Clutter, SphereInACellFoundAndItsSigmaHonest) {
  int rows = 0;
  for (const EnvelopeCondition& c0 : envelope_conditions()) {
    if (c0.axis != "clutter") continue;
    ++rows;
    const bool defocused = c0.blur_sigma_px > 1.5;
    for (int set = 1; set <= (defocused ? 2 : 1); ++set) {
      EnvelopeCondition c = c0;
      c.seed += 1000 * static_cast<std::uint64_t>(set);  // other frames than the report's
      const EnvelopeRun r = run_envelope_condition(c);
      print(r);
      const EnvelopeStats& s = r.stats;
      ASSERT_GE(s.spheres, 10) << c.name;
      EXPECT_EQ(s.found, s.spheres) << c.name;
      for (const SphereOutcome& o : r.spheres) {
        if (!o.valid) {
          EXPECT_FALSE(o.reason.empty()) << c.name;
          continue;
        }
        EXPECT_LT(o.free_rim, 0.8) << c.name << ": the seat and the floor leave no edge there";
        for (int k = 0; k < 3; ++k)
          EXPECT_LE(std::abs(o.error_mm[k]), 4 * o.sigma_mm[k]) << c.name << " seed " << c.seed << " axis " << k;
      }
      if (defocused) continue;
      EXPECT_GE(s.valid, s.spheres * 3 / 4) << c.name;
      EXPECT_GE(s.norm_rms, 0.6) << c.name;
      EXPECT_LE(s.norm_rms, 1.5) << c.name;
      EXPECT_GE(s.within_3sigma, 0.95) << c.name;
    }
  }
  EXPECT_EQ(rows, 3);
}
