#include "sweep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>

#include "eval/envelope.hpp"

namespace sphered::tools {

using eval::EnvelopeCondition;
using eval::EnvelopeRun;
using eval::SphereOutcome;

namespace {

// One point of the envelope, every axis drawn independently: the corners
// where two or more axes meet are what the one-axis rows of the table never
// show. Contrast, noise and radius log-uniform; a 14 mm ball from 20 px up, a
// 7 mm ball below (a 28 mm ball at 10 px is 3.2 m away).
EnvelopeCondition draw(std::mt19937_64& rng, std::uint64_t seed) {
  std::uniform_real_distribution<double> u(0, 1);
  const auto log_u = [&](double a, double b) { return a * std::pow(b / a, u(rng)); };
  EnvelopeCondition c;
  c.seed = seed;
  const double look = u(rng);
  c.look = look < 0.5 ? sim::Look::bright : look < 0.7 ? sim::Look::backlit : sim::Look::lambert;
  c.lambert_ambient = 0.2 + 0.4 * u(rng);
  c.blur_sigma_px = 0.5 + 3.5 * u(rng);
  const double contrast = log_u(10, 235);
  c.background = 20;
  c.foreground = u(rng) < 0.1 ? 320 : 20 + contrast;
  c.noise_sigma = log_u(1, 10);
  c.image_radius_px = log_u(10, 400);
  c.radius_mm = c.image_radius_px < 20 ? 7 : 14;
  if (u(rng) < 0.25) {
    c.nuisance.highlight_level = 255;
    c.nuisance.vignetting_corner = 0.35;
    c.nuisance.gradient_x = 0.3;
    c.nuisance.gradient_y = -0.2;
  }
  if (u(rng) < 0.15) {
    c.nuisance.dust_radius_px = 3;
    c.nuisance.dust_angle_deg = 360 * u(rng);
  }
  if (u(rng) < 0.2) {
    c.occlusion = 0.1 + 0.3 * u(rng);
    c.occluder_level = u(rng) < 0.5 ? 0 : 120;
  }
  c.spheres_per_frame = c.image_radius_px > 200 ? 1 : (c.image_radius_px > 100 ? 2 : 4);
  c.frames = 1;
  char name[200];
  std::snprintf(name, sizeof name, "%s%s, blur %.1f, %s, noise %.1f, rho %.0f%s%s%s",
                c.look == sim::Look::bright    ? "bright"
                : c.look == sim::Look::backlit ? "backlit"
                                               : "Lambert ",
                c.look == sim::Look::lambert ? (std::to_string(int(100 * c.lambert_ambient)) + " %").c_str() : "",
                c.blur_sigma_px, c.foreground > 255 ? "clipped 320" : ("C " + std::to_string(int(contrast))).c_str(),
                c.noise_sigma, c.image_radius_px, c.nuisance.highlight_level > 0 ? ", highlight" : "",
                c.nuisance.dust_radius_px > 0 ? ", dust" : "",
                c.occlusion > 0 ? (", " + std::to_string(int(100 * c.occlusion)) + " % hidden").c_str() : "");
  c.name = name;
  return c;
}

}  // namespace

bool envelope_sweep(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::printf("### The envelope at random (%d conditions, seed %llu, one frame each)\n\n", n,
              static_cast<unsigned long long>(seed));
  std::printf("| # | condition | found / spheres | valid | \\|error\\|/sigma RMS | max | mean 3D error / bound |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  int spheres = 0, found = 0, valid = 0, within = 0, wrong = 0;
  double sq = 0;
  int nz = 0;
  std::map<std::string, int> reasons;
  for (int i = 0; i < n; ++i) {
    const EnvelopeCondition c = draw(rng, 1000 * seed + static_cast<std::uint64_t>(i));
    const EnvelopeRun r = eval::run_envelope_condition(c);
    double csq = 0, cmax = 0, ratio = 0;
    int cn = 0, cv = 0;
    for (const SphereOutcome& o : r.spheres) {
      ++spheres;
      if (!o.found) {
        ++reasons["not found"];
        continue;
      }
      ++found;
      if (!o.valid) {
        // Grouped by the reason's words before its first figure or colon; a
        // too uncertain sphere also by whether its scene's bound would have
        // allowed it (4 x the Cramer-Rao bound under sphere.max_sigma_mm's
        // default 1 mm: the pipeline, not the data, falls short there).
        std::string key = o.reason.substr(0, o.reason.find_first_of(":0123456789"));
        if (key.rfind("too uncertain", 0) == 0)
          key += 4 * o.bound_3d_mm < 1.0 ? " (4 x bound < 1 mm)" : " (4 x bound >= 1 mm)";
        ++reasons[key];
        continue;
      }
      ++valid;
      ++cv;
      double zmax = 0;
      for (int k = 0; k < 3; ++k) {
        const double z = o.error_mm[k] / o.sigma_mm[k];
        sq += z * z;
        csq += z * z;
        ++nz;
        ++cn;
        within += std::abs(z) <= 3;
        zmax = std::max(zmax, std::abs(z));
      }
      cmax = std::max(cmax, zmax);
      wrong += zmax > 5;
      ratio += o.error_3d_mm / std::max(o.bound_3d_mm, 1e-9);
    }
    std::printf("| %d | %s | %d / %zu | %d | %s | %s | %s |%s\n", i, c.name.c_str(), r.stats.found, r.spheres.size(),
                cv, cn ? std::to_string(std::sqrt(csq / cn)).substr(0, 4).c_str() : "-",
                cn ? std::to_string(cmax).substr(0, 4).c_str() : "-",
                cv ? std::to_string(ratio / cv).substr(0, 5).c_str() : "-", cmax > 5 ? " **silently wrong**" : "");
    std::fflush(stdout);
  }
  std::printf(
      "\nspheres %d, found %d (%.0f %%), valid %d (%.0f %%); over the valid: |error|/sigma RMS %.2f, %.1f %% "
      "within 3 sigma; valid beyond 5 sigma: %d\n\nwhy not valid:\n\n",
      spheres, found, 100.0 * found / std::max(spheres, 1), valid, 100.0 * valid / std::max(spheres, 1),
      nz ? std::sqrt(sq / nz) : 0.0, nz ? 100.0 * within / nz : 0.0, wrong);
  for (const auto& [k, v] : reasons) std::printf("- %d: %s\n", v, k.c_str());
  return wrong == 0;
}

}  // namespace sphered::tools
