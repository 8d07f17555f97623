#include "eval/experiments.hpp"

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgproc.hpp>

namespace sphered::eval {

const char* to_string(EdgeMethod m) { return enum_name(kEdgeMethodNames, m); }

EllipseProtocol paper_ellipse_protocol(int size, std::uint64_t seed) {
  EllipseProtocol p;
  p.image_size = size;
  p.a = size * 45.0 / 140.0;
  p.b = size * 30.0 / 140.0;
  p.seed = seed;
  return p;
}

StepExperiment paper_step_experiment(std::vector<cv::Vec3d> positions, std::uint64_t seed) {
  StepExperiment e;
  e.camera = sim::paper_camera();
  e.positions_mm = std::move(positions);
  e.radius_mm = 14;
  e.blur_sigma_px = 1.2;
  e.noise_sigma = 2;
  e.seed = seed;
  return e;
}

std::vector<cv::Vec3d> corner_positions(const CameraModel& cam, double z) {
  const cv::Size size = cam.image_size.value_or(cv::Size(2592, 1944));
  const double mx = 210, my = 190;  // keeps a ~110 px sphere image inside the frame
  std::vector<cv::Vec3d> out;
  for (cv::Point2d px : {cv::Point2d(mx, my), cv::Point2d(size.width - mx, my), cv::Point2d(mx, size.height - my),
                         cv::Point2d(size.width - mx, size.height - my)}) {
    const cv::Point2d xn = cam.undistort_to_normalized(px);
    out.push_back({xn.x * z, xn.y * z, z});
  }
  return out;
}

MultiSphereExperiment three_sphere_scene(sim::Look look, double z) {
  MultiSphereExperiment e;
  e.camera = sim::paper_camera();
  e.look = look;
  e.radius_mm = 14;
  const double s = z / 300.0;
  e.centres_mm = {{-110 * s, -20 * s, z}, {5 * s, 35 * s, z + 20}, {105 * s, -45 * s, z - 15}};
  e.seed = static_cast<std::uint64_t>(z) + (look == sim::Look::lambert ? 1 : 2);
  return e;
}

PipelineParams params_for(EdgeMethod method, CenterMethod center, double radius_mm) {
  PipelineParams p;
  p.radius_mm = radius_mm;
  p.center_method = center;
  p.edges.op = method == EdgeMethod::classic_zernike ? zernike::Operator::classic : zernike::Operator::improved;
  if (method == EdgeMethod::classic_zernike) {
    // The textbook operator: step model, no blur handling, no impulse filter.
    p.edges.ramp_correction = false;
    p.impulse_filter = false;
  }
  // Plausibility limits are for production; the experiments score every fit.
  p.max_fit_rms_px = 100;
  p.max_shape_error_px = 100;
  return p;
}

namespace {

Ellipse from_rotated_rect(const cv::RotatedRect& r) {
  Ellipse e{r.center.x, r.center.y, 0.5 * double(r.size.width), 0.5 * double(r.size.height), double(r.angle)};
  if (e.b > e.a) {
    std::swap(e.a, e.b);
    e.angle_deg += 90;
  }
  e.angle_deg = std::fmod(std::fmod(e.angle_deg, 180.0) + 180.0, 180.0);
  return e;
}

// The plain OpenCV pipeline: Otsu threshold of the whole image, external
// contours, cv::fitEllipse on each contour's (undistorted) pixel points.
std::vector<Ellipse> contour_ellipses(const cv::Mat& gray, const CameraModel& cam, double min_radius) {
  cv::Mat bin;
  cv::threshold(gray, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  if (cv::countNonZero(bin) * 2 > static_cast<int>(bin.total())) cv::bitwise_not(bin, bin);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::vector<Ellipse> out;
  std::vector<cv::Point2d> pts, und;
  for (const auto& c : contours) {
    if (c.size() < 20) continue;
    pts.assign(c.begin(), c.end());
    cam.undistort_pixels(pts, und);
    std::vector<cv::Point2f> f(und.begin(), und.end());
    const Ellipse e = from_rotated_rect(cv::fitEllipse(f));
    if (e.b >= min_radius) out.push_back(e);
  }
  std::sort(out.begin(), out.end(), [](const Ellipse& a, const Ellipse& b) { return a.cx < b.cx; });
  return out;
}

struct SphereEstimate {
  cv::Vec3d X;
  cv::Point2d center_px;
  double size_px = 0;  // (a + b) / 2 of the fitted (refined) ellipse, undistorted px
};

// Measures every sphere of a frame with the chosen method; ordered by u.
std::vector<SphereEstimate> measure_spheres(const cv::Mat& img, const CameraModel& cam, double radius_mm,
                                            EdgeMethod method, CenterMethod center) {
  std::vector<SphereEstimate> out;
  if (method == EdgeMethod::pixel_contour) {
    for (const Ellipse& e : contour_ellipses(img, cam, 5)) {
      const SphereSolution s = solve_sphere(center == CenterMethod::tangent ? CenterMethod::cone : center,
                                            conic_from_ellipse(e), {}, cam, radius_mm);
      if (s.ok) out.push_back({s.position_mm, s.center_px, 0.5 * (e.a + e.b)});
    }
    return out;
  }
  Pipeline pipe(cam, params_for(method, center, radius_mm));
  Frame f;
  f.image = img;
  const Measurement m = pipe.measure(f);
  for (const auto& s : m.spheres)
    if (s.valid) out.push_back({s.position_mm, s.center_px, 0.5 * (s.ellipse.a + s.ellipse.b)});
  return out;
}

sim::SceneSpec scene_for(const CameraModel& cam, const std::vector<cv::Vec3d>& centres, double radius, sim::Look look,
                         double blur, double noise, std::uint64_t seed) {
  sim::SceneSpec s;
  s.camera = cam;
  s.size = cam.image_size.value_or(cv::Size(2592, 1944));
  for (const auto& c : centres) s.spheres.push_back({c, radius});
  s.look = look;  // backlit swaps the renderer's levels itself
  s.blur_sigma_px = blur;
  s.noise.gaussian_sigma = noise;
  s.noise.seed = seed;
  return s;
}

}  // namespace

std::vector<cv::Vec3d> plain_opencv_centres(const cv::Mat& gray, const CameraModel& cam, double radius_mm) {
  std::vector<cv::Vec3d> out;
  for (const auto& s : measure_spheres(gray, cam, radius_mm, EdgeMethod::pixel_contour, CenterMethod::cone))
    out.push_back(s.X);
  return out;
}

std::optional<Ellipse> measure_ellipse(const cv::Mat& gray, EdgeMethod method) {
  CameraModel identity;  // fx = fy = 1, no distortion: undistorted px == px
  if (method == EdgeMethod::pixel_contour) {
    auto es = contour_ellipses(gray, identity, 3);
    if (es.empty()) return std::nullopt;
    return *std::max_element(es.begin(), es.end(), [](const Ellipse& a, const Ellipse& b) { return a.a < b.a; });
  }
  const PipelineParams p = params_for(method, CenterMethod::cone, 1.0);
  const auto blobs = segment_frame(gray, p.segment);
  if (blobs.empty()) return std::nullopt;
  const auto biggest = std::max_element(blobs.begin(), blobs.end(),
                                        [](const Blob& a, const Blob& b) { return a.radius_px < b.radius_px; });
  const zernike::EdgeDetector det(p.edges);
  BlobScratch scratch;
  const UndistortTable table(identity, gray.size());
  const BlobFit bf = fit_blob(gray, *biggest, identity, table, det, p, scratch);
  if (!bf.ok) return std::nullopt;
  return bf.fit.ellipse;
}

AxisStats ellipse_centre_protocol(const EllipseProtocol& p, EdgeMethod method) {
  AxisStats st;
  std::mt19937_64 rng(p.seed);
  std::uniform_real_distribution<double> off(-0.5, 0.5);
  const std::vector<double> densities = p.salt_pepper.empty() ? std::vector<double>{0.0} : p.salt_pepper;
  int k = 0;
  for (double density : densities) {
    for (int angle = 0; angle <= 165; angle += 15) {
      for (int o = 0; o < p.offsets_per_angle; ++o, ++k) {
        sim::EllipseImageSpec spec;
        spec.size = {p.image_size, p.image_size};
        spec.ellipse = {p.image_size / 2.0 + off(rng), p.image_size / 2.0 + off(rng), p.a, p.b, double(angle)};
        spec.blur_ksize = p.blur_ksize;
        spec.noise.salt_pepper_density = density;
        spec.noise.seed = p.seed * 1000003ULL + static_cast<std::uint64_t>(k);
        const cv::Mat img = sim::render_ellipse_image(spec);
        CentreSample s;
        s.angle_deg = angle;
        s.density = density;
        if (auto e = measure_ellipse(img, method)) {
          s.ok = true;
          s.dx = e->cx - spec.ellipse.cx;
          s.dy = e->cy - spec.ellipse.cy;
          st.mean_x += std::abs(s.dx);
          st.mean_y += std::abs(s.dy);
          st.max_x = std::max(st.max_x, std::abs(s.dx));
          st.max_y = std::max(st.max_y, std::abs(s.dy));
          ++st.n;
        } else {
          ++st.failed;
        }
        st.samples.push_back(s);
      }
    }
  }
  if (st.n) {
    st.mean_x /= st.n;
    st.mean_y /= st.n;
  }
  return st;
}

std::vector<cv::Vec3d> stage_positions(cv::Vec3d start, cv::Vec3d dir, double step, int frames) {
  dir /= cv::norm(dir);
  std::vector<cv::Vec3d> v;
  for (int i = 0; i < frames; ++i) v.push_back(start + dir * (step * i));
  return v;
}

StepStats distance_experiment(const StepExperiment& e, EdgeMethod method, CenterMethod center) {
  StepStats st;
  std::vector<std::optional<cv::Vec3d>> measured;
  for (std::size_t i = 0; i < e.positions_mm.size(); ++i) {
    const auto scene = scene_for(e.camera, {e.positions_mm[i]}, e.radius_mm, e.look, e.blur_sigma_px, e.noise_sigma,
                                 e.seed * 7919ULL + i);
    const cv::Mat img = sim::render_spheres(scene).image;
    const auto found = measure_spheres(img, e.camera, e.radius_mm, method, center);
    if (found.size() != 1) {
      ++st.failed;
      measured.emplace_back();
      continue;
    }
    measured.emplace_back(found[0].X);
    const double pe = cv::norm(found[0].X - e.positions_mm[i]);
    st.position_error_mm.push_back(pe);
    st.max_position = std::max(st.max_position, pe);
    st.mean_position += pe;
  }
  if (!st.position_error_mm.empty()) st.mean_position /= static_cast<double>(st.position_error_mm.size());
  for (std::size_t i = 1; i < measured.size(); ++i) {
    if (!measured[i] || !measured[i - 1]) continue;
    const double truth = cv::norm(e.positions_mm[i] - e.positions_mm[i - 1]);
    const double err = cv::norm(*measured[i] - *measured[i - 1]) - truth;
    st.step_error_mm.push_back(err);
    st.sum_abs_step += std::abs(err);
    st.max_abs_step = std::max(st.max_abs_step, std::abs(err));
  }
  if (!st.step_error_mm.empty()) st.mean_abs_step = st.sum_abs_step / static_cast<double>(st.step_error_mm.size());
  return st;
}

MultiSphereStats multi_sphere_experiment(const MultiSphereExperiment& e, EdgeMethod method, CenterMethod center) {
  MultiSphereStats st;
  const auto scene = scene_for(e.camera, e.centres_mm, e.radius_mm, e.look, e.blur_sigma_px, e.noise_sigma, e.seed);
  const auto rendered = sim::render_spheres(scene);
  const auto found = measure_spheres(rendered.image, e.camera, e.radius_mm, method, center);
  if (found.size() != e.centres_mm.size()) return st;
  st.all_found = true;
  // Match truth to measurements by projected centre (ids are by u).
  std::vector<cv::Vec3d> truth;
  for (const auto& f : found) {
    const sim::SphereTruth* best = nullptr;
    double bd = 1e300;
    for (const auto& t : rendered.truth) {
      const double d = cv::norm(t.projected_center_px - f.center_px);
      if (d < bd) bd = d, best = &t;
    }
    truth.push_back(best->center_mm);
    st.max_position_error_mm = std::max(st.max_position_error_mm, cv::norm(f.X - best->center_mm));
    st.mean_position_error_mm += cv::norm(f.X - best->center_mm) / static_cast<double>(found.size());
    st.size_errors_px.push_back(f.size_px - 0.5 * (best->ellipse_undistorted.a + best->ellipse_undistorted.b));
    st.range_errors_mm.push_back(cv::norm(f.X) - cv::norm(best->center_mm));
  }
  for (std::size_t i = 0; i < found.size(); ++i)
    for (std::size_t j = i + 1; j < found.size(); ++j) {
      const double err = std::abs(cv::norm(found[i].X - found[j].X) - cv::norm(truth[i] - truth[j]));
      st.max_distance_error_mm = std::max(st.max_distance_error_mm, err);
      st.mean_distance_error_mm += err;
      ++st.pairs;
    }
  if (st.pairs) st.mean_distance_error_mm /= st.pairs;
  return st;
}

MultiSeedStats multi_sphere_over_seeds(const MultiSphereExperiment& e, int draws, EdgeMethod method,
                                       CenterMethod center) {
  MultiSeedStats out;
  out.draws = draws;
  double distance_sum = 0, position_sum = 0;
  for (int k = 1; k <= draws; ++k) {
    MultiSphereExperiment ek = e;
    ek.seed = e.seed + 1000 * static_cast<std::uint64_t>(k);
    const MultiSphereStats st = multi_sphere_experiment(ek, method, center);
    if (!st.all_found) continue;
    ++out.frames_found;
    distance_sum += st.mean_distance_error_mm * st.pairs;
    out.pairs += st.pairs;
    out.max_distance_error_mm = std::max(out.max_distance_error_mm, st.max_distance_error_mm);
    position_sum += st.mean_position_error_mm;
    out.size_errors_px.insert(out.size_errors_px.end(), st.size_errors_px.begin(), st.size_errors_px.end());
    out.range_errors_mm.insert(out.range_errors_mm.end(), st.range_errors_mm.begin(), st.range_errors_mm.end());
  }
  if (out.pairs > 0) out.mean_distance_error_mm = distance_sum / out.pairs;
  if (out.frames_found > 0) out.mean_position_error_mm = position_sum / out.frames_found;
  return out;
}

}  // namespace sphered::eval
