// accuracy-report: re-runs the paper's experiments on sphered's simulator and
// prints markdown tables (ours beside the paper's published figures), and
// writes a PNG plot of centre error against rotation and of step errors.
//   accuracy-report [--plot FILE.png] [--quick]
// Fixed seeds: the same binary prints the same table.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "envelope_report.hpp"
#include "sweep.hpp"
#include "eval/experiments.hpp"

using namespace sphered;
using namespace sphered::eval;

namespace {

const EdgeMethod kMethods[] = {EdgeMethod::pixel_contour, EdgeMethod::classic_zernike, EdgeMethod::improved_zernike};

struct Plot {
  cv::Mat img;
  cv::Rect area;
  double xmin, xmax, ymin, ymax;
  Plot(cv::Mat canvas, cv::Rect a, double x0, double x1, double y0, double y1, const std::string& title,
       const std::string& xlabel, const std::string& ylabel)
      : img(std::move(canvas)), area(a), xmin(x0), xmax(x1), ymin(y0), ymax(y1) {
    cv::rectangle(img, area, cv::Scalar(0, 0, 0), 1);
    cv::putText(img, title, {area.x, area.y - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, xlabel, {area.x + area.width / 2 - 40, area.y + area.height + 36}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(img, ylabel, {area.x - 5, area.y + area.height + 52}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    for (int i = 0; i <= 4; ++i) {
      const double yv = ymin + (ymax - ymin) * i / 4;
      const cv::Point p = map(xmin, yv);
      cv::line(img, p, {area.x + area.width, p.y}, cv::Scalar(225, 225, 225), 1);
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.3f", yv);
      cv::putText(img, buf, {area.x - 58, p.y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
    for (int i = 0; i <= 5; ++i) {
      const double xv = xmin + (xmax - xmin) * i / 5;
      const cv::Point p = map(xv, ymin);
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.0f", xv);
      cv::putText(img, buf, {p.x - 10, p.y + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    }
  }
  cv::Point map(double x, double y) const {
    const double fx = (x - xmin) / (xmax - xmin), fy = (std::min(std::max(y, ymin), ymax) - ymin) / (ymax - ymin);
    return {area.x + static_cast<int>(fx * area.width), area.y + area.height - static_cast<int>(fy * area.height)};
  }
  void series(const std::vector<cv::Point2d>& pts, cv::Scalar color, const std::string& label, int slot) {
    for (std::size_t i = 0; i < pts.size(); ++i) {
      cv::circle(img, map(pts[i].x, pts[i].y), 3, color, cv::FILLED, cv::LINE_AA);
      if (i) cv::line(img, map(pts[i - 1].x, pts[i - 1].y), map(pts[i].x, pts[i].y), color, 1, cv::LINE_AA);
    }
    const cv::Point l(area.x + area.width - 200, area.y + 16 + 18 * slot);
    cv::line(img, l, l + cv::Point(20, 0), color, 2);
    cv::putText(img, label, l + cv::Point(26, 4), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
};

std::vector<cv::Point2d> error_by_angle(const AxisStats& s) {
  std::map<double, std::pair<double, int>> acc;
  for (const auto& c : s.samples)
    if (c.ok) {
      acc[c.angle_deg].first += std::hypot(c.dx, c.dy);
      acc[c.angle_deg].second += 1;
    }
  std::vector<cv::Point2d> v;
  for (const auto& [a, e] : acc) v.push_back({a, e.first / e.second});
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  std::string plot_path = "accuracy-report.png";
  std::string envelope_csv = "accuracy-envelope.csv";
  bool envelope = true;
  double frames_scale = 1.0;
  std::string only;
  int sweep = 0;
  unsigned long long sweep_seed = 1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--plot") && i + 1 < argc)
      plot_path = argv[++i];
    else if (!std::strcmp(argv[i], "--envelope-csv") && i + 1 < argc)
      envelope_csv = argv[++i];
    else if (!std::strcmp(argv[i], "--no-envelope"))
      envelope = false;
    else if (!std::strcmp(argv[i], "--envelope-only"))
      envelope = true, plot_path.clear();
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc)
      only = argv[++i];
    else if (!std::strcmp(argv[i], "--quick"))
      frames_scale = 0.5;
    else if (!std::strcmp(argv[i], "--sweep") && i + 1 < argc)
      sweep = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--sweep-seed") && i + 1 < argc)
      sweep_seed = std::strtoull(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--help") || !std::strcmp(argv[i], "-h")) {
      std::printf(
          "usage: accuracy-report [--plot FILE.png] [--envelope-csv FILE.csv] [--no-envelope | --envelope-only]\n"
          "                       [--quick] [--only TEXT] [--sweep N [--sweep-seed S]]\n"
          "Re-runs the paper's accuracy experiments on the simulator (fixed seeds) and prints\n"
          "markdown tables with the paper's published figures beside ours, then the envelope table\n"
          "(issue #11) and its per-sphere CSV (plot it with tools/accuracy-report/plot_envelope.py).\n"
          "--quick renders half the envelope's frames; --only TEXT runs only the envelope rows whose\n"
          "name contains TEXT (e.g. --only cluttered), and nothing else. --sweep N draws N conditions of\n"
          "the envelope at random, every axis at once (one frame each), prints them and the totals, and\n"
          "exits 1 if any sphere was reported valid beyond 5 sigma.\n");
      return 0;
    } else {
      std::fprintf(stderr, "accuracy-report: unknown argument '%s' (try --help)\n", argv[i]);
      return 2;
    }
  }
  cv::setNumThreads(1);
  if (sweep > 0) return sphered::tools::envelope_sweep(sweep, sweep_seed) ? 0 : 1;
  if (!only.empty()) plot_path.clear();  // the chosen rows only
  if (plot_path.empty()) {               // --envelope-only, --only
    std::printf("### The envelope (issue #11)\n\n");
    return sphered::tools::envelope_report(envelope_csv, frames_scale, only) ? 0 : 1;
  }

  // ---- 1. ellipse centre protocol
  std::printf("### Ellipse-centre error, the paper's protocol\n\n");
  std::printf(
      "5x5 Gaussian blur, rotations 0-165 deg in 15 deg steps, 4 random sub-pixel centre offsets per rotation;\n"
      "semi-axes 45x30 px (140x140) and 90x60 px (280x280). Errors in px, |measured - true| per axis.\n\n");
  std::printf("| case | method | mean x / y (ours) | max x / y (ours) | paper mean x / y | paper max x / y |\n");
  std::printf("|---|---|---|---|---|---|\n");
  struct PaperRow {
    const char* mean;
    const char* max;
  };
  const std::map<std::pair<int, EdgeMethod>, PaperRow> paper = {
      {{140, EdgeMethod::classic_zernike}, {"0.173 / 0.169", "0.346 / 0.400"}},
      {{140, EdgeMethod::improved_zernike}, {"0.066 / 0.051", "0.140 / 0.100"}},
      {{280, EdgeMethod::classic_zernike}, {"0.109 / 0.116", "0.200 / 0.200"}},
      {{280, EdgeMethod::improved_zernike}, {"0.031 / 0.036", "0.150 / 0.150"}}};
  std::map<EdgeMethod, AxisStats> for_plot;
  for (int size : {140, 280}) {
    for (EdgeMethod m : kMethods) {
      const AxisStats s = ellipse_centre_protocol(paper_ellipse_protocol(size, size == 140 ? 11 : 12), m);
      if (size == 140) for_plot[m] = s;
      auto it = paper.find({size, m});
      std::printf("| %dx%d | %s | %.4f / %.4f | %.4f / %.4f | %s | %s |\n", size, size, to_string(m), s.mean_x,
                  s.mean_y, s.max_x, s.max_y, it != paper.end() ? it->second.mean : "-",
                  it != paper.end() ? it->second.max : "-");
    }
  }
  for (int size : {140, 280}) {
    EllipseProtocol p = paper_ellipse_protocol(size, 13 + static_cast<std::uint64_t>(size));
    p.salt_pepper = {0.0, 0.05, 0.10, 0.15, 0.20};
    p.offsets_per_angle = 1;
    for (EdgeMethod m : kMethods) {
      const AxisStats s = ellipse_centre_protocol(p, m);
      const bool imp = m == EdgeMethod::improved_zernike;
      std::printf("| %dx%d, salt & pepper 0-0.2 | %s | %.4f / %.4f | %.4f / %.4f | %s | %s |\n", size, size,
                  to_string(m), s.mean_x, s.mean_y, s.max_x, s.max_y, imp ? "0.025 / 0.021" : "-",
                  imp ? "0.043 / 0.048" : "-");
    }
  }

  // ---- 2. distance experiment
  std::printf("\n### Distance experiment (paper camera, 28 mm ball, Z ~ 300 mm, blur 1.2 px, noise 2 grey levels)\n\n");
  std::printf("Error of each consecutive-frame distance, mm; \"before\" = ray through the ellipse centre.\n\n");
  std::printf(
      "| experiment | method | before: mean / max | after: mean / max | 3D error max after | paper before | paper "
      "after |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  const auto g10a = stage_positions({-25, 44, 300}, {1, 0, 0}, 10, 6);
  const auto g10b = stage_positions({40, -25, 295}, {0, 1, 0}, 10, 6);
  const auto g5 = stage_positions({-25, -30, 305}, {1, 0, 0}, 5, 11);
  std::vector<cv::Point2d> steps_before, steps_after;
  for (EdgeMethod m : kMethods) {
    for (int g = 0; g < 3; ++g) {
      const auto& pos = g == 0 ? g10a : g == 1 ? g10b : g5;
      const auto e = paper_step_experiment(pos, g == 2 ? 41 : 31);
      const StepStats before = distance_experiment(e, m, CenterMethod::ellipse_centre);
      const StepStats after = distance_experiment(e, m, CenterMethod::cone);
      if (m == EdgeMethod::improved_zernike && g == 0) {
        for (std::size_t i = 0; i < after.step_error_mm.size(); ++i) {
          steps_before.push_back({double(i + 1), std::abs(before.step_error_mm[i])});
          steps_after.push_back({double(i + 1), std::abs(after.step_error_mm[i])});
        }
      }
      const char* name = g == 0   ? "10 mm steps, group 1 (y = 44 mm)"
                         : g == 1 ? "10 mm steps, group 2 (x = 40 mm)"
                                  : "5 mm steps (11 frames)";
      const char* pb = g == 2 ? "sum 0.862" : "mean 0.084, range 0.038-0.150";
      const char* pa = g == 2 ? "sum 0.162" : "mean 0.020 / 0.023, range 0.006-0.036";
      const bool imp = m == EdgeMethod::improved_zernike;
      if (g == 2)
        std::printf("| %s | %s | sum %.4f, max %.4f | sum %.4f, max %.4f | %.4f | %s | %s |\n", name, to_string(m),
                    before.sum_abs_step, before.max_abs_step, after.sum_abs_step, after.max_abs_step,
                    after.max_position, imp ? pb : "-", imp ? pa : "-");
      else
        std::printf("| %s | %s | %.4f / %.4f | %.4f / %.4f | %.4f | %s | %s |\n", name, to_string(m),
                    before.mean_abs_step, before.max_abs_step, after.mean_abs_step, after.max_abs_step,
                    after.max_position, imp ? pb : "-", imp ? pa : "-");
    }
  }

  // ---- 3. corners and centre methods
  std::printf("\n### 3D position near the image corners, by centre method (improved Zernike; mm)\n\n");
  const std::vector<cv::Vec3d> corners = corner_positions(sim::paper_camera(), 300);
  std::printf("| centre method | corners: mean / max 3D error | 10 mm group 1: step mean / max |\n|---|---|---|\n");
  for (CenterMethod c :
       {CenterMethod::ellipse_centre, CenterMethod::vieta, CenterMethod::cone, CenterMethod::tangent}) {
    const StepStats s = distance_experiment(paper_step_experiment(corners, 51), EdgeMethod::improved_zernike, c);
    const StepStats g = distance_experiment(paper_step_experiment(g10a, 31), EdgeMethod::improved_zernike, c);
    std::printf("| %s | %.4f / %.4f | %.5f / %.5f |\n", sphered::to_string(c), s.mean_position, s.max_position,
                g.mean_abs_step, g.max_abs_step);
  }

  // ---- 4. shaded and backlit
  std::printf("\n### Three spheres in one frame: Lambert-shaded and backlit (improved Zernike, cone; mm)\n\n");
  // The test's frame (fixed seed) and, because one frame of 3 pairs is a small
  // sample, the same scene under 12 further noise seeds.
  constexpr int kSeeds = 12;
  std::printf(
      "Blur 1 px, noise 2 grey levels, contrast 180 (Lambert: 35 %% of it left at the limb). \"test frame\": the "
      "fixed-seed frame the tests assert; \"%d frames\": the same scene under %d other noise seeds, %d pairs.\n\n",
      kSeeds, kSeeds, 3 * kSeeds);
  std::printf(
      "| look | Z (mm) | test frame: distance error max | test frame: 3D error max | %d frames: distance error "
      "mean / max | %d frames: 3D error mean | %d frames: sd of size (px) / range (mm) |\n"
      "|---|---|---|---|---|---|---|\n",
      kSeeds, kSeeds, kSeeds);
  for (sim::Look look : {sim::Look::lambert, sim::Look::backlit}) {
    for (double z : {250.0, 400.0, 600.0}) {
      const MultiSphereExperiment e = three_sphere_scene(look, z);
      const MultiSphereStats st = multi_sphere_experiment(e, EdgeMethod::improved_zernike, CenterMethod::cone);
      const MultiSeedStats ms = multi_sphere_over_seeds(e, kSeeds, EdgeMethod::improved_zernike, CenterMethod::cone);
      const auto sd = [](const std::vector<double>& v) {
        double m = 0, q = 0;
        for (double x : v) m += x;
        m /= static_cast<double>(v.size());
        for (double x : v) q += (x - m) * (x - m);
        return std::sqrt(q / static_cast<double>(v.size() - 1));
      };
      if (!st.all_found || ms.frames_found < kSeeds) {
        std::printf("| %s | %.0f | not all found (%d of %d frames) | - | - | - | - |\n", sim::to_string(look), z,
                    ms.frames_found, kSeeds);
        continue;
      }
      std::printf("| %s | %.0f | %.4f | %.4f | %.4f / %.4f | %.4f | %.4f / %.4f |\n", sim::to_string(look), z,
                  st.max_distance_error_mm, st.max_position_error_mm, ms.mean_distance_error_mm,
                  ms.max_distance_error_mm, ms.mean_position_error_mm, sd(ms.size_errors_px), sd(ms.range_errors_mm));
    }
  }

  // ---- plot
  cv::Mat canvas(520, 1100, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar colors[] = {cv::Scalar(40, 40, 200), cv::Scalar(200, 120, 30), cv::Scalar(30, 150, 30)};
  double ymax = 0.01;
  for (auto& [m, s] : for_plot)
    for (auto& p : error_by_angle(s)) ymax = std::max(ymax, p.y);
  Plot a(canvas, {80, 40, 430, 400}, 0, 165, 0, ymax * 1.1, "140x140 ellipse: mean centre error by rotation",
         "rotation (deg)", "error (px)");
  int slot = 0;
  for (EdgeMethod m : kMethods) a.series(error_by_angle(for_plot[m]), colors[slot], to_string(m), slot), ++slot;
  double smax = 0.001;
  for (auto& p : steps_before) smax = std::max(smax, p.y);
  Plot b(a.img, {620, 40, 430, 400}, 1, 5, 0, smax * 1.1, "10 mm steps: |distance error| per step", "step",
         "error (mm)");
  b.series(steps_before, colors[0], "before correction", 0);
  b.series(steps_after, colors[2], "after correction", 1);
  if (!cv::imwrite(plot_path, b.img)) {
    std::fprintf(stderr, "accuracy-report: cannot write %s\n", plot_path.c_str());
    return 1;
  }
  std::printf("\nplot written to %s\n", plot_path.c_str());
  if (envelope) {
    std::printf("\n### The envelope (issue #11)\n\n");
    if (!sphered::tools::envelope_report(envelope_csv, frames_scale)) {
      std::fprintf(stderr, "accuracy-report: cannot write %s\n", envelope_csv.c_str());
      return 1;
    }
    std::printf("\nper-sphere CSV written to %s\n", envelope_csv.c_str());
  }
  return 0;
}
