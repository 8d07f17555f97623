// Speed of the measurement core on one rendered 2592x1944 frame with three
// spheres (paper camera, blur 1.2 px, noise 2). One thread (cv::setNumThreads(1)).
//   ./build/bench/pipeline_bench            all figures + ratios
// Figures, not pass/fail: these machines are shared and noisy.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"

using namespace sphered;

namespace {

// Three balls of radius_mm at ~300 mm in the paper camera's full frame.
sim::SceneSpec scene(double radius_mm = 14, std::uint64_t seed = 5) {
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.size = {2592, 1944};
  s.spheres = {{{-90, -30, 300}, radius_mm}, {{0, 20, 300}, radius_mm}, {{95, -10, 310}, radius_mm}};
  s.blur_sigma_px = 1.2;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = seed;
  return s;
}

sim::RenderedFrame render(sim::Look look, double blur = 1.2) {
  sim::SceneSpec s = scene();
  s.look = look;
  s.blur_sigma_px = blur;
  return sim::render_spheres(s);
}

const sim::RenderedFrame& frame() {
  static const sim::RenderedFrame f = render(sim::Look::bright);
  return f;
}

// The same scene Lambert-shaded: the profile refinement runs on every frame.
const sim::RenderedFrame& shaded_frame() {
  static const sim::RenderedFrame f = render(sim::Look::lambert);
  return f;
}

// The same scene defocused (blur 3 px): the operator runs on the 15x15 /
// 17x17 pair (the window grows with the edge width).
const sim::RenderedFrame& defocused_frame() {
  static const sim::RenderedFrame f = render(sim::Look::bright, 3.0);
  return f;
}

// The nominal scene with a dark straight-edged object over ~30 % of each
// sphere's rim: the free-arc selection and refit run on every frame.
// Defocused under noise (blur 3.9 px, noise 5, sphere 151 on 20): the
// operator's width estimate collapses on some spheres, which are measured
// again from the wide profile's width (fit_blob), tracked ones too.
const sim::RenderedFrame& defocused_noisy_frame() {
  static const sim::RenderedFrame f = [] {
    sim::SceneSpec s = scene();
    s.blur_sigma_px = 3.9;
    s.noise.gaussian_sigma = 5;
    s.foreground = 151;
    return sim::render_spheres(s);
  }();
  return f;
}

const sim::RenderedFrame& occluded_frame() {
  static const sim::RenderedFrame f = [] {
    sim::SceneSpec s = scene();
    const sim::RenderedFrame plain = sim::render_spheres(s);
    for (const sim::SphereTruth& t : plain.truth) {
      // A band right of the centre: its left edge a chord at 0.6 rho (a 30 %
      // share of the rim hidden), wide enough to reach past the sphere.
      const double rho = 0.5 * (t.ellipse_undistorted.a + t.ellipse_undistorted.b);
      const cv::Point2d c = t.projected_center_distorted_px;
      const double x0 = c.x + 0.6 * rho, x1 = c.x + 1.6 * rho, y0 = c.y - 1.3 * rho, y1 = c.y + 1.3 * rho;
      s.occluders.push_back({{{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, 15});
    }
    return sim::render_spheres(s);
  }();
  return f;
}

// Three small balls (5 mm at 300 mm, ~11 px image radius): their size is the
// profile fit's (the blurred disc's step) on every frame.
const sim::RenderedFrame& small_frame() {
  static const sim::RenderedFrame f = sim::render_spheres(scene(2.5, 6));
  return f;
}

// Times pipe.measure on `image` after `warm_up` untimed frames (ROIs, widths).
void run_pipeline(benchmark::State& st, const PipelineParams& p, const cv::Mat& image, int warm_up) {
  Pipeline pipe(sim::paper_camera(), p);
  Frame f;
  f.image = image;
  for (int k = 0; k < warm_up; ++k) pipe.measure(f);
  std::size_t found = 0, valid = 0;
  for (auto _ : st) {
    Measurement m = pipe.measure(f);
    found = m.spheres.size();
    valid = static_cast<std::size_t>(
        std::count_if(m.spheres.begin(), m.spheres.end(), [](const SphereResult& r) { return r.valid; }));
    benchmark::DoNotOptimize(m);
  }
  st.counters["spheres"] = static_cast<double>(found);
  st.counters["valid"] = static_cast<double>(valid);
}

void BM_PipelineCold(benchmark::State& st) {
  PipelineParams p;
  p.tracking = false;
  run_pipeline(st, p, frame().image, 0);
}

void BM_PipelineSteadyState(benchmark::State& st) { run_pipeline(st, PipelineParams{}, frame().image, 1); }

void BM_PipelineSteadyStateShaded(benchmark::State& st) { run_pipeline(st, PipelineParams{}, shaded_frame().image, 1); }

// A cold shaded frame: the look decision (the wide profile fit with its test)
// on every sphere.
void BM_PipelineColdShaded(benchmark::State& st) {
  PipelineParams p;
  p.tracking = false;
  run_pipeline(st, p, shaded_frame().image, 0);
}

// Defocused: cold (the window levels are searched from 7x7 / 9x9 up) and in
// steady state (the tracked width starts at its level).
void BM_PipelineColdDefocused(benchmark::State& st) {
  PipelineParams p;
  p.tracking = false;
  run_pipeline(st, p, defocused_frame().image, 0);
}
void BM_PipelineSteadyStateDefocused(benchmark::State& st) {
  run_pipeline(st, PipelineParams{}, defocused_frame().image, 1);
}

void BM_PipelineColdDefocusedNoisy(benchmark::State& st) {
  PipelineParams p;
  p.tracking = false;
  run_pipeline(st, p, defocused_noisy_frame().image, 0);
}
void BM_PipelineSteadyStateDefocusedNoisy(benchmark::State& st) {
  run_pipeline(st, PipelineParams{}, defocused_noisy_frame().image, 1);
}

void BM_PipelineSteadyStateOccluded(benchmark::State& st) {
  run_pipeline(st, PipelineParams{}, occluded_frame().image, 1);
}

void BM_PipelineColdSmall(benchmark::State& st) {
  PipelineParams p;
  p.tracking = false;
  run_pipeline(st, p, small_frame().image, 0);
}
void BM_PipelineSteadyStateSmall(benchmark::State& st) { run_pipeline(st, PipelineParams{}, small_frame().image, 1); }

// The periodic full search while tracking (segmentation.redetect_every): the
// cold search plus the tracked spheres' carried state. Every frame is one here.
void BM_PipelineRedetect(benchmark::State& st) {
  PipelineParams p;
  p.redetect_every = 1;
  run_pipeline(st, p, frame().image, 2);
}

// A cluttered cell (issue 16): the same three spheres in front of a brick
// wall over a bright floor, lit from above. Otsu separates floor from wall
// here; the edge search (segment_edges) finds the spheres.
const sim::RenderedFrame& cluttered_frame() {
  static const sim::RenderedFrame f = [] {
    sim::SceneSpec s;
    s.camera = sim::paper_camera();
    s.size = {2592, 1944};
    s.spheres = {{{-90, -30, 300}, 14}, {{0, 20, 300}, 14}, {{95, -10, 310}, 14}};
    s.foreground = 210;
    s.blur_sigma_px = 1.2;
    s.noise.gaussian_sigma = 2;
    s.noise.seed = 5;
    cv::Mat b(s.size, CV_8UC1, cv::Scalar(40));
    cv::RNG rng(5);
    const int floor_y = 1230;  // behind the lower third of the middle sphere
    for (int y = 0; y < floor_y; y += 48)
      for (int x = -((y / 48) % 2) * 60; x < s.size.width; x += 120)
        cv::rectangle(b, cv::Rect(x + 4, y + 4, 112, 40), cv::Scalar(rng.uniform(45, 95)), cv::FILLED);
    cv::rectangle(b, cv::Rect(0, floor_y, s.size.width, s.size.height - floor_y), cv::Scalar(185), cv::FILLED);
    cv::GaussianBlur(b, b, cv::Size(0, 0), 1.5);
    s.backdrop.image = b;
    s.backdrop.top_light = 0.5;
    return sim::render_spheres(s);
  }();
  return f;
}

PipelineParams cell_params(EdgeSearch es, bool tracking) {
  PipelineParams p;
  p.tracking = tracking;
  p.segment.edge_search = es;
  p.expected_spheres = 3;  // auto: the fast path finds 2 of the 3 here, so the edge search runs
  p.expected_zmin_mm = 250;
  p.expected_zmax_mm = 350;
  return p;
}

// Cold frames of the cluttered cell: the edge search on every frame ...
void BM_EdgeSearchCold(benchmark::State& st) {
  run_pipeline(st, cell_params(EdgeSearch::always, false), cluttered_frame().image, 0);
}
// ... the same without sphere.expected_range_mm (every radius 8-972 px searched) ...
void BM_EdgeSearchColdNoRange(benchmark::State& st) {
  PipelineParams p = cell_params(EdgeSearch::always, false);
  p.expected_zmin_mm = p.expected_zmax_mm = 0;
  run_pipeline(st, p, cluttered_frame().image, 0);
}
// ... auto: Otsu first (2 of the 3 spheres), then edges: the worst cold frame.
void BM_EdgeSearchColdAuto(benchmark::State& st) {
  run_pipeline(st, cell_params(EdgeSearch::automatic, false), cluttered_frame().image, 0);
}
// Steady state there: the rays re-find each rim around last frame's.
void BM_EdgeSearchSteady(benchmark::State& st) {
  run_pipeline(st, cell_params(EdgeSearch::automatic, true), cluttered_frame().image, 2);
}
// The candidate stage alone (decimate, Hough, rays, RANSAC), with the range.
void BM_StageSegmentEdges(benchmark::State& st) {
  Pipeline pipe(sim::paper_camera(), cell_params(EdgeSearch::always, false));
  for (auto _ : st) benchmark::DoNotOptimize(segment_edges(cluttered_frame().image, pipe.params().segment));
}

void BM_ThresholdFloor(benchmark::State& st) {
  cv::Mat out;
  for (auto _ : st) {
    cv::threshold(frame().image, out, 100, 255, cv::THRESH_BINARY);
    benchmark::DoNotOptimize(out.data);
  }
}

// What an engineer would write with plain OpenCV: threshold, contours, fitEllipse.
void BM_PlainOpenCV(benchmark::State& st) {
  cv::Mat bin;
  std::vector<std::vector<cv::Point>> contours;
  std::size_t n = 0;
  for (auto _ : st) {
    cv::threshold(frame().image, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    n = 0;
    for (const auto& c : contours)
      if (c.size() > 100) {
        benchmark::DoNotOptimize(cv::fitEllipse(c));
        ++n;
      }
  }
  st.counters["spheres"] = static_cast<double>(n);
}

// Per-stage cost of the steady-state path, summed over the frame's spheres
// (where the time goes; the stages run in this order in Pipeline::measure):
// tracked contours, bands thinned as the pipeline does, edge widths seeded from
// the previous frame, no profile refinement for these unshaded spheres (the
// profile stage shows what a first frame's look decision costs).
struct Stages {
  CameraModel cam = sim::paper_camera();
  PipelineParams p;
  zernike::EdgeDetector det{p.edges};
  UndistortTable table{cam, {2592, 1944}};
  std::vector<Blob> prior = segment_frame(frame().image, p.segment);
  std::vector<Blob> blobs = segment_tracked(frame().image, p.segment, prior);
  std::vector<std::vector<cv::Point>> bands, full_bands;
  std::vector<zernike::EdgeDetector::WidthSeed> seeds;
  std::vector<std::vector<zernike::EdgePoint>> edges;
  std::vector<std::vector<cv::Point2d>> undist;
  std::vector<EllipseFit> fits;
  BlobScratch scratch;  // the stages' buffers, reused as the Pipeline reuses its own
  Stages() {
    for (const Blob& b : blobs) {
      full_bands.emplace_back();
      band_from_contour(b.contour, b.roi, p.band_half_width_px, full_bands.back());
      bands.push_back(full_bands.back());
      thin_band(bands.back(), p.max_candidates);
      edges.emplace_back();
      const zernike::EdgeStats st = det.detect(frame().image, bands.back(), edges.back());
      seeds.push_back({st.width_var_r, st.width_var_q});
      std::vector<cv::Point2d> d;
      for (const auto& e : edges.back()) d.push_back({e.x, e.y});
      undist.emplace_back();
      cam.undistort_pixels(d, undist.back());
      fits.push_back(fit_ellipse_robust(undist.back(), p.fit));
    }
  }
};
Stages& stages() {
  static Stages s;
  return s;
}

void BM_StageSegmentTracked(benchmark::State& st) {
  Stages& s = stages();
  for (auto _ : st) benchmark::DoNotOptimize(segment_tracked(frame().image, s.p.segment, s.prior, s.scratch.segment));
}
void BM_StageBand(benchmark::State& st) {
  Stages& s = stages();
  std::vector<cv::Point> band;
  for (auto _ : st)
    for (const Blob& b : s.blobs) {
      band_from_contour(b.contour, b.roi, s.p.band_half_width_px, band, s.scratch.segment);
      thin_band(band, s.p.max_candidates);
    }
  st.counters["candidates"] = static_cast<double>(s.bands[0].size());
}
void BM_StageEdges(benchmark::State& st) {
  Stages& s = stages();
  std::vector<zernike::EdgePoint> out;
  for (auto _ : st)
    for (std::size_t i = 0; i < s.bands.size(); ++i) {
      out.clear();
      s.det.detect(frame().image, s.bands[i], out, &s.seeds[i], s.scratch.edges);
    }
  st.counters["edge_points"] = static_cast<double>(s.edges[0].size());
}
void BM_StageUndistort(benchmark::State& st) {
  Stages& s = stages();
  std::vector<cv::Point2d> d, u;
  for (auto _ : st)
    for (const auto& e : s.edges) {
      d.clear();
      for (const auto& p : e) d.push_back({p.x, p.y});
      s.cam.undistort_pixels(d, u);
    }
}
void BM_StageEllipseFit(benchmark::State& st) {
  Stages& s = stages();
  FitScratch scratch;  // what the Pipeline keeps per measuring thread
  for (auto _ : st)
    for (const auto& u : s.undist) benchmark::DoNotOptimize(fit_ellipse_robust(u, s.p.fit, scratch));
}
void BM_StageProfile(benchmark::State& st) {
  Stages& s = stages();
  for (auto _ : st)
    for (std::size_t i = 0; i < s.blobs.size(); ++i)
      benchmark::DoNotOptimize(fit_silhouette_profile(frame().image, {0, 0}, s.full_bands[i], s.fits[i].ellipse,
                                                      s.table, s.scratch.profile));
}

BENCHMARK(BM_PipelineCold)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineSteadyState)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineRedetect)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineSteadyStateShaded)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EdgeSearchCold)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EdgeSearchColdNoRange)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EdgeSearchColdAuto)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EdgeSearchSteady)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StageSegmentEdges)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineColdShaded)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineColdDefocused)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineSteadyStateDefocused)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineColdDefocusedNoisy)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineSteadyStateDefocusedNoisy)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineSteadyStateOccluded)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineColdSmall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PipelineSteadyStateSmall)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ThresholdFloor)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PlainOpenCV)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StageSegmentTracked)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StageBand)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StageEdges)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StageUndistort)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StageEllipseFit)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_StageProfile)->Unit(benchmark::kMicrosecond);

// Console output as usual, plus the ratios docs/accuracy-and-speed.md quotes.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, double> ms;
  // With --benchmark_repetitions the median of the repetitions is used (the
  // figure least disturbed by other load on a shared machine).
  std::map<std::string, bool> from_median;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs) {
      if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median") {
        ms[r.run_name.function_name] = r.GetAdjustedRealTime() * (r.time_unit == benchmark::kMicrosecond ? 1e-3 : 1.0);
        from_median[r.run_name.function_name] = true;
      } else if (r.run_type == Run::RT_Iteration && r.iterations > 0 && !from_median[r.run_name.function_name]) {
        ms[r.run_name.function_name] = r.real_accumulated_time * 1e3 / static_cast<double>(r.iterations);
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  benchmark::Initialize(&argc, argv);
  RatioReporter rep;
  benchmark::RunSpecifiedBenchmarks(&rep);
  const auto get = [&](const char* n) { return rep.ms.count(n) ? rep.ms[n] : 0.0; };
  const double cold = get("BM_PipelineCold"), steady = get("BM_PipelineSteadyState");
  const double redetect = get("BM_PipelineRedetect");
  const double floor = get("BM_ThresholdFloor"), plain = get("BM_PlainOpenCV");
  if (cold > 0 && steady > 0 && floor > 0 && plain > 0) {
    std::printf("\nper frame (2592x1944, 3 spheres, 1 thread, moment loop %s):\n", zernike::moment_loop());
    std::printf("  pipeline cold          %8.3f ms  (target <= 10 ms)\n", cold);
    std::printf("  pipeline steady state  %8.3f ms  (target <= 2.5 ms)\n", steady);
    if (redetect > 0)
      std::printf("  periodic full search   %8.3f ms  (every segmentation.redetect_every frames)\n", redetect);
    if (get("BM_PipelineSteadyStateShaded") > 0)
      std::printf("  steady, Lambert-shaded %8.3f ms  (profile refinement every frame)\n",
                  get("BM_PipelineSteadyStateShaded"));
    if (get("BM_PipelineColdShaded") > 0)
      std::printf("  cold, Lambert-shaded   %8.3f ms  (look decision on every sphere)\n", get("BM_PipelineColdShaded"));
    if (get("BM_PipelineColdDefocused") > 0)
      std::printf("  cold, defocused 3 px   %8.3f ms  (window levels searched)\n", get("BM_PipelineColdDefocused"));
    if (get("BM_PipelineSteadyStateDefocused") > 0)
      std::printf("  steady, defocused 3 px %8.3f ms  (15x15 / 17x17 windows)\n",
                  get("BM_PipelineSteadyStateDefocused"));
    if (get("BM_PipelineColdDefocusedNoisy") > 0)
      std::printf("  cold, defocused 3.9 px, noise 5 %8.3f ms  (collapsed widths measured again)\n",
                  get("BM_PipelineColdDefocusedNoisy"));
    if (get("BM_PipelineSteadyStateDefocusedNoisy") > 0)
      std::printf("  steady, defocused 3.9 px, noise 5 %6.3f ms\n", get("BM_PipelineSteadyStateDefocusedNoisy"));
    if (get("BM_PipelineSteadyStateOccluded") > 0)
      std::printf("  steady, 30 %% occluded  %8.3f ms  (free arc selected and refitted)\n",
                  get("BM_PipelineSteadyStateOccluded"));
    if (get("BM_PipelineColdSmall") > 0)
      std::printf("  cold, 11 px images     %8.3f ms  (sized by their profile)\n", get("BM_PipelineColdSmall"));
    if (get("BM_PipelineSteadyStateSmall") > 0)
      std::printf("  steady, 11 px images   %8.3f ms\n", get("BM_PipelineSteadyStateSmall"));
    std::printf("  cv::threshold floor    %8.3f ms\n", floor);
    std::printf("  plain OpenCV pipeline  %8.3f ms\n", plain);
    std::printf("  steady / threshold     %8.2f x\n", steady / floor);
    std::printf("  plain OpenCV / steady  %8.2f x faster than plain OpenCV\n", plain / steady);
    std::printf("  plain OpenCV / cold    %8.2f x\n", plain / cold);
  }
  if (get("BM_EdgeSearchCold") > 0) {
    std::printf(
        "\ncluttered cell (brick wall, bright floor, top light; 2592x1944, 3 spheres, expected range 250-350 mm):\n");
    std::printf("  edge search, cold            %8.3f ms\n", get("BM_EdgeSearchCold"));
    std::printf("  edge search, cold, no range  %8.3f ms\n", get("BM_EdgeSearchColdNoRange"));
    std::printf("  auto: Otsu, then edges       %8.3f ms\n", get("BM_EdgeSearchColdAuto"));
    std::printf("  steady state (rim rays)      %8.3f ms\n", get("BM_EdgeSearchSteady"));
    std::printf("  candidate stage alone        %8.3f ms\n", get("BM_StageSegmentEdges"));
  }
  const char* stages[][2] = {
      {"BM_StageSegmentTracked", "tracked contours"}, {"BM_StageBand", "bands (thinned)"},
      {"BM_StageEdges", "improved Zernike edges"},    {"BM_StageUndistort", "undistort edge points"},
      {"BM_StageEllipseFit", "robust ellipse fit"},   {"BM_StageProfile", "profile look decision (first frame only)"}};
  bool header = false;
  for (const auto& [name, what] : stages) {
    if (get(name) <= 0) continue;
    if (!header) std::printf("\nsteady-state stages, all spheres of the frame:\n");
    header = true;
    std::printf("  %-42s %8.3f ms\n", what, get(name));
  }
  benchmark::Shutdown();
  return 0;
}
