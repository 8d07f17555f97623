#include "envelope_report.hpp"

#include <cmath>
#include <limits>
#include <cstdio>
#include <map>
#include <memory>
#include <string>

#include "gradmax.hpp"
#include "eval/envelope.hpp"

namespace sphered::tools {

namespace {

std::string mm(double v) {
  if (v < 0) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.4f", v);
  return b;
}

}  // namespace

bool envelope_report(const std::string& csv_path, double frames_scale, const std::string& only) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> csv(nullptr, &std::fclose);
  if (!csv_path.empty()) {
    csv.reset(std::fopen(csv_path.c_str(), "w"));
    if (!csv) return false;
    std::fprintf(csv.get(),
                 "condition,axis,axis_value,look,blur_px,contrast,noise,image_radius_px,hidden_fraction,"
                 "found,valid,error_3d_mm,sigma_3d_mm,bound_3d_mm,norm_x,norm_y,norm_z,opencv_error_3d_mm,"
                 "gradmax_error_3d_mm,free_rim,reason\n");
  }
  std::printf(
      "| condition | spheres found / valid | CRB RMS 3D (mm) | sphered mean / max 3D (mm) | |error|/sigma RMS | "
      "within 3 sigma | plain OpenCV mean / max (mm) | gradient-max prototype mean / max (mm) | why invalid (most "
      "often) |\n"
      "|---|---|---|---|---|---|---|---|---|\n");
  for (eval::EnvelopeCondition c : eval::envelope_conditions()) {
    if (!only.empty() && c.name.find(only) == std::string::npos) continue;
    c.frames = std::max(1, static_cast<int>(std::lround(c.frames * frames_scale)));
    const eval::EnvelopeRun run = eval::run_envelope_condition(c, nullptr, &gradient_maximum_spheres);
    const eval::EnvelopeStats& s = run.stats;
    std::map<std::string, int> reasons;
    for (const eval::SphereOutcome& o : run.spheres)
      if (o.found && !o.valid) ++reasons[o.reason.substr(0, o.reason.find_first_of(":(0123456789"))];
    std::string why = "-";
    int most = 0;
    for (const auto& [r, k] : reasons)
      if (k > most) most = k, why = r + " (" + std::to_string(k) + ")";
    std::printf("| %s | %d of %d / %d | %s | %s / %s | %.2f | %.0f %% | %s / %s (%d) | %s / %s (%d) | %s |\n",
                c.name.c_str(), s.found, s.spheres, s.valid, mm(s.bound_3d_mm).c_str(),
                s.valid ? mm(s.mean_3d_mm).c_str() : "-", s.valid ? mm(s.max_3d_mm).c_str() : "-", s.norm_rms,
                100 * s.within_3sigma, mm(s.opencv_mean_3d_mm).c_str(), mm(s.opencv_max_3d_mm).c_str(), s.opencv_found,
                mm(s.peer_mean_3d_mm).c_str(), mm(s.peer_max_3d_mm).c_str(), s.peer_found, why.c_str());
    std::fflush(stdout);
    if (!csv) continue;
    const double contrast = std::abs(c.foreground - c.background);
    for (const eval::SphereOutcome& o : run.spheres) {
      const auto z = [&](int k) {
        return o.valid && o.sigma_mm[k] > 0 ? o.error_mm[k] / o.sigma_mm[k] : std::numeric_limits<double>::quiet_NaN();
      };
      std::fprintf(csv.get(),
                   "\"%s\",%s,%g,%s,%g,%g,%g,%.3f,%.4f,%d,%d,%.6g,%.6g,%.6g,%.4g,%.4g,%.4g,%.6g,%.6g,%.3f,\"%s\"\n",
                   c.name.c_str(), c.axis.c_str(), c.axis_value, sim::to_string(c.look), c.blur_sigma_px, contrast,
                   c.noise_sigma, o.image_radius_px, o.hidden_fraction, o.found, o.valid,
                   o.valid ? o.error_3d_mm : std::numeric_limits<double>::quiet_NaN(),
                   o.valid ? cv::norm(o.sigma_mm) : std::numeric_limits<double>::quiet_NaN(), o.bound_3d_mm, z(0), z(1),
                   z(2), o.opencv_error_3d_mm, o.peer_error_3d_mm, o.free_rim, o.reason.c_str());
    }
  }
  return true;
}

}  // namespace sphered::tools
