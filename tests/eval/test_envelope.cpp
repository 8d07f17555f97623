// Issue #11: the per-sphere uncertainty is honest, partially occluded spheres
// are measured from their free arc or rejected, and the Cramer-Rao bound the
// envelope report prints is right. Fixed seeds; the renderer's truth only
// scores.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <random>
#include <string>
#include <tuple>

#include "eval/crb.hpp"
#include "eval/envelope.hpp"

#include <opencv2/imgproc.hpp>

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

namespace {

// Spheres pooled over several runs: summarise() of them all, and what it does
// not give - the largest |error| / sigma and the mean range error / sigma.
struct NormStats {
  std::vector<SphereOutcome> all;
  int valid = 0, invalid = 0;
  double max = 0, range_sum = 0;
  void add(const SphereOutcome& o) {
    if (!o.found) return;
    all.push_back(o);
    if (!o.valid) {
      ++invalid;
      EXPECT_FALSE(o.reason.empty());
      return;
    }
    ++valid;
    for (int k = 0; k < 3; ++k) max = std::max(max, std::abs(o.error_mm[k] / o.sigma_mm[k]));
    range_sum += o.error_mm[2] / o.sigma_mm[2];
  }
  EnvelopeStats stats() const { return summarise(all); }
  double rms() const { return stats().norm_rms; }
  double share_within() const { return stats().within_3sigma; }
  double mean_range() const { return valid ? range_sum / valid : 0; }
};

}  // namespace

// A Lambert-shaded sphere's size is the profile fit's, and so is its size's
// sigma (shaded_size_cov in measure/pipeline.cpp). While the sigma was the
// Zernike fit's, whose residuals the limb ramp inflates, these scenes gave
// |error| / sigma RMS 0.56-0.64 at a 60 % limb (too cautious); each set below
// is other placements than the report's.
TEST(Uncertainty, HonestForShadedSpheres) {
  for (double ambient : {0.2, 0.6}) {
    NormStats st;
    for (std::uint64_t set = 1; set <= 4; ++set) {
      EnvelopeCondition c = base("Lambert, limb at " + std::to_string(int(100 * ambient)) + " %",
                                 80 + static_cast<std::uint64_t>(10 * ambient) + 1000 * set);
      c.look = sim::Look::lambert;
      c.lambert_ambient = ambient;
      const EnvelopeRun r = run_envelope_condition(c);
      print(r);
      EXPECT_EQ(r.stats.valid, r.stats.spheres) << c.name;
      for (const SphereOutcome& o : r.spheres) st.add(o);
    }
    const double rms_px = st.stats().norm_rms_px;
    std::printf("limb at %d %%, four sets: |e|/sigma RMS %.2f (px %.2f), within 3 sigma %.1f %%\n", int(100 * ambient),
                st.rms(), rms_px, 100 * st.share_within());
    EXPECT_GE(st.rms(), 0.7);
    EXPECT_LE(st.rms(), 1.5);
    EXPECT_GE(st.share_within(), 0.95);
    // The centre's sigma is still the Zernike fit's, somewhat cautious on a
    // limb (0.70-0.82 in px at 60 %, docs/accuracy-and-speed.md).
    EXPECT_GE(rms_px, 0.6);
    EXPECT_LE(rms_px, 1.5);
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

// Below ~12 px of image radius (2.7 half-widths of the 9 x 9 window) the edge
// operator's first-order curvature terms no longer hold and its rim reads too
// large (|error| / sigma RMS 2.4-3.1 at 10-12 px, the range 2.3 sigma short,
// when the Zernike size was used there); the size of such a sphere is the
// profile fit's, with the blurred disc's exact step and its own sigma. Blur
// moves the switch (12 edge sigmas): at blur 2 px, 18-22 px images read the
// range 1.3 sigma short with the Zernike size. The sets straddle the switches
// (off-axis spheres image larger: 10-12.7 px at 10 px). Under 9 px the
// centre's sigma no longer holds: rejected. The tolerance is lifted: a 28 mm
// ball at 10 px is 3.2 m away (1 sigma ~1 mm).
TEST(Uncertainty, SmallImagesSizedByTheirProfileHonest) {
  PipelineParams p;
  p.max_sigma_mm = 100;
  for (auto [blur, rho, threshold] :
       {std::tuple{1.0, 10.0, 12.15}, std::tuple{2.0, 18.0, 22.0}, std::tuple{3.0, 11.0, 33.0}}) {
    NormStats st;
    int below = 0, above = 0;
    for (std::uint64_t set = 1; set <= 3; ++set) {
      EnvelopeCondition c = base("image radius " + std::to_string(int(rho)) + " px, blur " + std::to_string(int(blur)),
                                 70 + set + 10 * static_cast<std::uint64_t>(blur));
      c.image_radius_px = rho;
      c.blur_sigma_px = blur;
      const EnvelopeRun r = run_envelope_condition(c, &p);
      print(r);
      EXPECT_EQ(r.stats.valid, r.stats.spheres) << c.name;
      for (const SphereOutcome& o : r.spheres) {
        (o.image_radius_px < threshold ? below : above) += 1;
        st.add(o);
      }
    }
    const EnvelopeStats s = st.stats();
    std::printf(
        "blur %.0f, %.0f px: %d below ~%.1f px, %d above; |e|/sigma RMS %.2f (px %.2f), within 3 sigma "
        "%.1f %%, mean range error %+.2f sigma\n",
        blur, rho, below, threshold, above, s.norm_rms, s.norm_rms_px, 100 * s.within_3sigma, st.mean_range());
    EXPECT_GT(below, 20);
    if (blur < 3) {
      EXPECT_GT(above, 4);
    }
    EXPECT_GE(s.norm_rms, 0.7);
    EXPECT_LE(s.norm_rms, 1.5);
    EXPECT_GE(s.within_3sigma, 0.95);
    EXPECT_LE(s.norm_rms_px, 1.5);
    EXPECT_LE(std::abs(st.mean_range()), 0.5);  // the Zernike size: -2.3 at 10-12 px, -1.3 at blur 2, 18-22 px
  }
  EnvelopeCondition tiny = base("image radius 7 px", 79);
  tiny.image_radius_px = 7;
  const EnvelopeRun r = run_envelope_condition(tiny, &p);
  print(r);
  int rejected = 0;
  for (const SphereOutcome& o : r.spheres)
    if (o.found && o.image_radius_px < 8.5) {
      EXPECT_FALSE(o.valid) << o.image_radius_px;
      rejected += o.reason.find("too small") != std::string::npos;
    }
  EXPECT_GT(rejected, 4);
}

// Without the profile stage there is no size below the operator's range.
TEST(Uncertainty, SmallImagesRejectedWithoutTheProfileStage) {
  PipelineParams p;
  p.max_sigma_mm = 100;
  p.profile_refine = false;
  EnvelopeCondition c = base("image radius 10 px, no profile stage", 71);
  c.image_radius_px = 10;
  const EnvelopeRun r = run_envelope_condition(c, &p);
  print(r);
  int small = 0;
  for (const SphereOutcome& o : r.spheres) {
    ASSERT_TRUE(o.found);
    if (o.image_radius_px < 11.9) {
      ++small;
      EXPECT_FALSE(o.valid) << o.image_radius_px;
      EXPECT_NE(o.reason.find("edges.profile_refine is off"), std::string::npos) << o.reason;
    }
  }
  EXPECT_GT(small, 10);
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

namespace {

// A point of the envelope where several axes meet (the random sweep's
// corners), as a condition: base() with these levels.
struct Corner {
  const char* name;
  sim::Look look;
  double ambient, blur, fg, noise, rho, occlusion, occluder;
  int spheres, frames;
  bool highlight = false;  // with vignetting and a light gradient
};

EnvelopeCondition condition_of(const Corner& k, std::uint64_t seed) {
  EnvelopeCondition c = base(k.name, seed);
  c.look = k.look;
  c.lambert_ambient = k.ambient;
  c.blur_sigma_px = k.blur;
  c.foreground = k.fg;
  c.noise_sigma = k.noise;
  c.image_radius_px = k.rho;
  c.occlusion = k.occlusion;
  c.occluder_level = k.occluder;
  c.spheres_per_frame = k.spheres;
  c.frames = k.frames;
  if (k.highlight) {
    c.nuisance.highlight_level = 255;
    c.nuisance.vignetting_corner = 0.35;
    c.nuisance.gradient_x = 0.3;
    c.nuisance.gradient_y = -0.2;
  }
  return c;
}

}  // namespace

// Corners of the envelope where two of its axes meet, drawn by a random sweep
// over the whole envelope (look x blur x contrast x noise x radius x
// nuisances x occlusion, one frame each): each reported spheres valid 8-44
// sigma off. A shaded sphere's limb went unseen on a partly hidden rim (the
// band's look test) or was never corrected (an edge-search rim solved from
// its edge points), a clipped edge behind an occluder kept the Zernike size,
// and a backlit sphere before a clipped panel, rejected as clipped by the
// threshold search, was measured as a plain step by the edge search.
// Later sweeps (seeds 2-5) found four more, 5-40 sigma off and valid: a
// Lambert sphere clipped inside its limb under a wide blur (the censored
// profile's look in doubt, the blend of the two sizes wrong), a Lambert sphere
// whose edge-search rim missed a fifth of the rim behind an object (read flat
// from the whole rim's profile, the object in it), the same clipped inside its
// limb (not censored: the band, at the rim, is not clipped). And the rho 218
// corner gave 9-12 sigma where its rim's gap held no edge points at all and
// was not taken for an occlusion. And a Lambert sphere whose specular
// highlight reached into the wide profile (0.2 px of growth, 5-7 sigma; the
// direction screen in profile_refine.cpp, whose second look caught the one
// placement in twelve its first did not).
// Whatever is measured here must be within its sigma; what cannot be must say
// why.
TEST(Uncertainty, EnvelopeCornersNeverSilentlyWrong) {
  const Corner corners[] = {
      {"Lambert 37 %, blur 1.8, noise 5.5, 14 % hidden", sim::Look::lambert, 0.37, 1.77, 177, 5.5, 162, 0.14, 0, 2, 3},
      {"Lambert 37 %, blur 2.2, noise 4.1 (edge-search rims)", sim::Look::lambert, 0.37, 2.18, 178, 4.1, 119, 0, 0, 2,
       6},
      {"clipped 320, blur 2.5, 38 % hidden", sim::Look::bright, 0.35, 2.51, 320, 1.5, 35, 0.38, 0, 4, 2},
      {"clipped 320, blur 2.1, 15 % hidden by a grey object", sim::Look::bright, 0.35, 2.14, 320, 1.4, 109, 0.15, 120,
       2, 3},
      {"Lambert 47 %, blur 2.0, 15 % hidden, rho 218", sim::Look::lambert, 0.47, 1.98, 80, 1.4, 218, 0.15, 0, 1, 4},
      {"backlit, panel clipped at 320, blur 3.9", sim::Look::backlit, 0.35, 3.9, 320, 2.1, 60, 0, 0, 4, 2},
      {"Lambert 57 %, clipped 320, blur 3.4, noise 6.4", sim::Look::lambert, 0.57, 3.4, 320, 6.4, 76, 0, 0, 4, 3},
      {"Lambert 54 %, C 49, blur 1.2, 21 % hidden by a grey object", sim::Look::lambert, 0.54, 1.2, 69, 1.8, 114, 0.21,
       120, 2, 4},
      {"Lambert 52 %, clipped 320, noise 10, 12 % hidden", sim::Look::lambert, 0.52, 1.0, 320, 10, 81, 0.12, 0, 4, 2},
      {"Lambert 37 %, C 229, blur 3.1, highlight", sim::Look::lambert, 0.37, 3.1, 250, 2.7, 49, 0, 0, 4, 3, true},
  };
  std::uint64_t seed = 900;
  for (const Corner& k : corners) {
    const EnvelopeRun r = run_envelope_condition(condition_of(k, ++seed));
    print(r);
    EXPECT_GT(r.stats.found, 0) << k.name;
    for (const SphereOutcome& o : r.spheres) {
      if (!o.found) continue;
      if (!o.valid) {
        EXPECT_FALSE(o.reason.empty());
        continue;
      }
      for (int a = 0; a < 3; ++a)
        EXPECT_LE(std::abs(o.error_mm[a] / o.sigma_mm[a]), 5.0)
            << k.name << ": axis " << a << ", error " << o.error_mm[a] << " mm, sigma " << o.sigma_mm[a];
    }
  }
}

// Defocused edges under noise: the edge operator's own width estimate rests
// on its window's moments and collapses on some spheres (blur 3.9 px, noise
// 5: read as 0 with the 7x7 pair, the edge 1-1.5 px outside the silhouette),
// or falls short by up to 4x at the wider window it reaches: all were
// rejected before (fit residual, or lost). The wide profile's blur has them
// measured again at the window it asks for (fit_blob), the size's sigma then
// covering the plain step's answer; collapsed again, sized by the plain step
// (one of those 1.5 px off the ellipse, beyond the step fit: 5.7 sigma, now
// rejected). Their points scatter by 0.3-1.3 px of white residual, which
// fit.max_rms_px no longer rejects (it limits the residual's shape part).
// Every sphere found, 22 of 24 valid (none before), every valid one within
// 5 sigma and >= 95 % within 3; the sigma is cautious on the first corner
// (|error|/sigma RMS ~0.6).
TEST(Uncertainty, DefocusedNoisyEdgesMeasuredAgainAtTheProfilesWidth) {
  const Corner corners[] = {
      {"bright, blur 3.9, C 131, noise 5, rho 100", sim::Look::bright, 0.35, 3.9, 151, 5, 100, 0, 0, 4, 3},
      {"backlit, blur 3.0, C 120, noise 6, rho 80", sim::Look::backlit, 0.35, 3.0, 140, 6, 80, 0, 0, 4, 3},
  };
  std::uint64_t seed = 940;
  double sq = 0;
  int n = 0, within = 0, valid = 0, spheres = 0;
  for (const Corner& k : corners) {
    const EnvelopeRun r = run_envelope_condition(condition_of(k, ++seed));
    print(r);
    EXPECT_EQ(r.stats.found, r.stats.spheres) << k.name;
    valid += r.stats.valid;
    spheres += r.stats.spheres;
    for (const SphereOutcome& o : r.spheres) {
      if (!o.valid) {
        EXPECT_FALSE(o.reason.empty());
        continue;
      }
      for (int a = 0; a < 3; ++a) {
        const double z = o.error_mm[a] / o.sigma_mm[a];
        EXPECT_LE(std::abs(z), 5.0) << k.name << ": axis " << a << ", error " << o.error_mm[a] << " mm";
        sq += z * z;
        within += std::abs(z) <= 3;
        ++n;
      }
    }
  }
  EXPECT_GE(4 * valid, 3 * spheres);  // 22 of 24
  ASSERT_GT(n, 0);
  EXPECT_GE(std::sqrt(sq / n), 0.45);
  EXPECT_LE(std::sqrt(sq / n), 1.5);
  EXPECT_GE(within, 0.95 * n);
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
// every sphere is measured, and none is wrong. Before the free arc's sphere fit
// was checked against its ellipse fit (and while the tangent fit's
// convergence test flipped with the optimisation level, the cone answering
// instead: 0.35 mm at 35 % under -O1), spheres of the occlusion envelope came
// out 3-5 sigma off as valid; before the free share was read at the junctions
// (hidden_share in measure/arc_select.cpp) and empty sectors inside the chord
// counted as hidden, some were flagged though measurable (a chord's points in
// the refit: "fit residual 3-4 px"; a 62 % arc read as 59.7 %).
TEST(Occlusion, NearTheFreeRimGateValidWithinThreeSigmaOrFlagged) {
  int valid = 0, invalid = 0;
  expect_valid_within_3_sigma_or_flagged({0.37, 0.38}, valid, invalid);
  EXPECT_EQ(valid, 80);
  EXPECT_EQ(invalid, 0);
}

// The envelope's end and past it: at 39-40 % hidden (61-60 % of the rim
// free, sphere.min_free_rim) every sphere is measured; at 42-45 % a sphere is
// measured or flagged with its reason. What is measured obeys its sigma as the
// issue asks - RMS |error| / sigma in [0.7, 1.5], >= 95 % within 3 sigma over
// these conditions - and is never grossly wrong (6 sigma). Not "every sphere
// within 3 sigma": one free arc of "39 %, level 0" is a 3.9-sigma draw of its
// own noise (5.5 of its reported sigma): the same scene under 156 other noise
// draws (78 measured) gave a Gaussian image-radius error, kurtosis 2.9, sd
// 0.0047 px, about 1.6x the Cramer-Rao bound of that 192-degree arc
// (FreeArcSigmaHonestOverNoiseDraws checks such draws). No honest sigma covers
// a draw that far out.
TEST(Occlusion, AtTheFreeRimGateHonestOrFlagged) {
  NormStats st;
  int beyond_invalid = 0;
  for (double share : {0.39, 0.40, 0.42, 0.45})
    for (double level : {0.0, 70.0}) {
      const EnvelopeCondition c = occluded(share, level);
      const EnvelopeRun r = run_envelope_condition(c);
      print(r);
      for (const SphereOutcome& o : r.spheres) st.add(o);
      if (share <= 0.40) {
        EXPECT_EQ(r.stats.valid, r.stats.spheres) << c.name;
      } else {
        beyond_invalid += r.stats.spheres - r.stats.valid;
      }
      if (r.stats.valid > 0) {
        EXPECT_LE(r.stats.rms_3d_mm, std::max(0.02, 4 * r.stats.bound_3d_mm)) << c.name;
      }
    }
  std::printf("pooled: valid %d invalid %d  |e|/sigma RMS %.2f  within 3 sigma %.1f %%  max %.2f\n", st.valid,
              st.invalid, st.rms(), 100 * st.share_within(), st.max);
  EXPECT_GT(beyond_invalid, 20);  // the gate is here
  EXPECT_GE(st.rms(), 0.7);
  EXPECT_LE(st.rms(), 1.5);
  EXPECT_GE(st.share_within(), 0.95);
  EXPECT_LE(st.max, 6.0);
}

// The scenes of "occluded 39 %, level 0" under new noise draws: at the free
// rim's gate, the free arc's sigma is what its errors obey, and its range is
// not biased. Before the free arc was measured again on its own candidates
// (remeasure_free_arc in measure/pipeline.cpp: the detector's curvature near
// the junctions had mixed rim and chord), the range came out too far on
// average by 0.32 of its sigma here (0.01 now).
TEST(Occlusion, FreeArcSigmaHonestOverNoiseDraws) {
  NormStats st;
  for (std::uint64_t draw = 1; draw <= 8; ++draw) {
    EnvelopeCondition c = occluded(0.39, 0.0);
    c.frames = 4;
    c.noise_seed = draw;
    const EnvelopeRun r = run_envelope_condition(c);
    for (const SphereOutcome& o : r.spheres) st.add(o);
  }
  std::printf(
      "valid %d invalid %d  |e|/sigma RMS %.2f  within 3 sigma %.1f %%  max %.2f  mean range error %.2f sigma\n",
      st.valid, st.invalid, st.rms(), 100 * st.share_within(), st.max, st.mean_range());
  ASSERT_GT(st.valid, 60);
  EXPECT_GE(st.rms(), 0.7);
  EXPECT_LE(st.rms(), 1.5);
  EXPECT_GE(st.share_within(), 0.95);
  EXPECT_LE(std::abs(st.mean_range()), 0.25);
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

namespace {

// One sphere of image radius ~60 px at a random place away from the border,
// in front of a dark background that holds a wedge of the sphere's own grey
// (from its centre outwards, `missing` of the circumference): there the rim
// has no contrast, as where a sphere meets a fixture of its colour.
struct WedgeOutcome {
  bool found = false, valid = false;
  std::string reason;
  double free_rim = 1;
  cv::Vec3d error_mm, sigma_mm;
};

WedgeOutcome measure_with_wedge(double missing, std::mt19937_64& rng) {
  const CameraModel cam = sim::paper_camera();
  const cv::Size size = *cam.image_size;
  const double R = 14, range = cam.fx * R / 60.0;
  std::uniform_real_distribution<double> U(0, 1);
  const cv::Point2d px(size.width * (0.2 + 0.6 * U(rng)), size.height * (0.2 + 0.6 * U(rng)));
  const cv::Point2d xn = cam.undistort_to_normalized(px);
  cv::Vec3d dir(xn.x, xn.y, 1.0);
  dir /= cv::norm(dir);
  sim::SceneSpec scene;
  scene.camera = cam;
  scene.size = size;
  scene.background = 20;
  scene.foreground = 200;
  scene.blur_sigma_px = 1.0;
  scene.noise.gaussian_sigma = 2.0;
  scene.noise.seed = rng();
  scene.spheres.push_back({dir * range, R});
  const cv::Point2d c = cam.project(dir * range);
  const double a0 = 2 * std::numbers::pi * U(rng), a1 = a0 + 2 * std::numbers::pi * missing;
  std::vector<cv::Point> wedge{cv::Point(cvRound(c.x), cvRound(c.y))};
  for (int k = 0; k <= 32; ++k) {
    const double a = a0 + (a1 - a0) * k / 32.0;
    wedge.emplace_back(cvRound(c.x + 300 * std::cos(a)), cvRound(c.y + 300 * std::sin(a)));
  }
  scene.backdrop.image = cv::Mat(size, CV_8UC1, cv::Scalar(20));
  cv::fillPoly(scene.backdrop.image, std::vector<std::vector<cv::Point>>{wedge}, cv::Scalar(200), cv::LINE_AA);
  const sim::RenderedFrame rendered = sim::render_spheres(scene);
  PipelineParams prm;
  prm.radius_mm = R;
  prm.segment.edge_search = EdgeSearch::always;
  prm.expected_zmin_mm = 0.7 * range;
  prm.expected_zmax_mm = 1.25 * range;
  Pipeline pipe(cam, prm);
  Frame frame;
  frame.image = rendered.image;
  const Measurement m = pipe.measure(frame);
  const sim::SphereTruth& t = rendered.truth.front();
  WedgeOutcome o;
  for (const SphereResult& r : m.spheres) {
    if (cv::norm(r.center_px - t.projected_center_px) > 10) continue;
    o.found = true;
    o.valid = r.valid;
    o.reason = r.reason;
    o.free_rim = r.free_rim;
    if (r.valid) {
      o.error_mm = r.position_mm - t.center_mm;
      o.sigma_mm = r.sigma_mm;
    }
  }
  return o;
}

}  // namespace

// The switch in Pipeline::measure_blob between the two models of an edge-search
// rim: with under 99 % of the circumference holding a sphere edge it is solved
// from its tangent rays (split-arc check, covariance cover), a whole rim from
// its ellipse. On both sides of it, close to it (whole rims read 0.996-1.0, a
// 1 % wedge ~0.985) and well below, every sphere is valid and its error covered
// by its sigma (none beyond 4 sigma, |error| / sigma RMS in [0.6, 1.5]). With
// the switch at 90 %, the ellipse of a rim missing 4-9 % was 1-3 sigma too
// large every time (over these frames RMS 1.24 and a mean range error of -1.0
// sigma, against 0.89 and +0.21 now). 0.99 is the pipeline's kPartialRimShare.
TEST(Clutter, PartialRimSwitchHonestOnBothSidesOfIt) {
  std::mt19937_64 rng(20261222);
  int below = 0, above = 0, n = 0;
  double sq = 0;
  double bias[2] = {0, 0};  // sum of the signed range error / sigma, below and at or above the switch
  for (double missing : {0.0, 0.0, 0.01, 0.02, 0.04, 0.07, 0.11, 0.14}) {
    for (int f = 0; f < 6; ++f) {
      const WedgeOutcome o = measure_with_wedge(missing, rng);
      ASSERT_TRUE(o.found) << missing << " frame " << f;
      EXPECT_TRUE(o.valid) << missing << " frame " << f << ": " << o.reason;
      if (!o.valid) continue;
      (o.free_rim < 0.99 ? below : above) += 1;
      bias[o.free_rim < 0.99 ? 0 : 1] += o.error_mm[2] / o.sigma_mm[2];
      for (int k = 0; k < 3; ++k) {
        const double z = o.error_mm[k] / o.sigma_mm[k];
        EXPECT_LE(std::abs(z), 4.0) << missing << " frame " << f << " axis " << k << " free rim " << o.free_rim;
        sq += z * z;
        ++n;
      }
    }
  }
  std::printf("rim below the switch %d, at or above %d; |error| / sigma RMS %.2f over %d\n", below, above,
              std::sqrt(sq / std::max(1, n)), n);
  std::printf("mean range error / sigma: below %.2f, at or above %.2f\n", bias[0] / std::max(1, below),
              bias[1] / std::max(1, above));
  EXPECT_GE(below, 8);
  EXPECT_GE(above, 8);
  // Neither side biased on average. The tangent rays of a wedged rim were
  // short by 0.67 sigma over these frames while the edge points beside the
  // junctions (whose operator window reaches into the wedge) were kept; with
  // them left out (refine_rim, kJunctionPx) +0.21. The mean of 36 normalised
  // errors scatters by ~0.17, of 12 by ~0.29: limits 0.6 and 1.0. The ellipse
  // across such a gap was 1-3 sigma short every time (switch at 90 %: -1.0).
  EXPECT_LT(std::abs(bias[0] / std::max(1, below)), 0.6);
  EXPECT_LT(std::abs(bias[1] / std::max(1, above)), 1.0);
  ASSERT_GT(n, 0);
  EXPECT_GE(std::sqrt(sq / n), 0.6);
  EXPECT_LE(std::sqrt(sq / n), 1.5);
}
