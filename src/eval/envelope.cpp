#include "eval/envelope.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>

#include "eval/crb.hpp"
#include "eval/experiments.hpp"
#include "measure/sphere.hpp"
#include "sim/clutter.hpp"

namespace sphered::eval {

namespace {

// Uniform in [lo, hi) from the raw 64-bit engine: the same numbers with every
// standard library (std::uniform_real_distribution is not specified exactly).
double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// Points of the silhouette in distorted pixels (the image the renderer draws).
std::vector<cv::Point2d> distorted_rim(const Ellipse& e, const CameraModel& cam, int n) {
  std::vector<cv::Point2d> out;
  const double th = e.angle_deg * std::numbers::pi / 180.0;
  for (int i = 0; i < n; ++i) {
    const double t = 2 * std::numbers::pi * (i + 0.5) / n;
    const double x = e.a * std::cos(t), y = e.b * std::sin(t);
    const cv::Point2d p(e.cx + x * std::cos(th) - y * std::sin(th), e.cy + x * std::sin(th) + y * std::cos(th));
    out.push_back(cam.distort_normalized(cam.normalized_from_pixel(p)));
  }
  return out;
}

bool inside_convex(const std::vector<cv::Point2d>& poly, cv::Point2d p) {
  int sign = 0;
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const cv::Point2d a = poly[i], b = poly[(i + 1) % poly.size()];
    const double c = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
    const int s = c > 0 ? 1 : (c < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0)
      sign = s;
    else if (s != sign)
      return false;
  }
  return true;
}

struct Placed {
  cv::Vec3d X;
  cv::Point2d centre_px;  // distorted
  double rho = 0;         // distorted-image radius (approx.)
  std::vector<cv::Point2d> occluder;
};

double range_for_radius(double rho_px, double f_px, double radius_mm) {
  // On the axis the silhouette's radius is f tan(theta), sin(theta) = R / l.
  return radius_mm * std::sqrt(1 + (f_px / rho_px) * (f_px / rho_px));
}

// The pipeline is configured as an integrator would for this condition: the
// sphere's radius and, in a cluttered cell, the range band to search
// (EnvelopeCondition::cluttered in envelope.hpp); a caller's own band is kept.
PipelineParams condition_params(const EnvelopeCondition& c, const PipelineParams* params, double range) {
  PipelineParams prm = params ? *params : PipelineParams{};
  prm.radius_mm = c.radius_mm;
  if (c.cluttered && !(prm.expected_zmin_mm > 0)) {
    // In z, not range: a sphere in the paper camera's corner at this range
    // has z down to 0.81 x range.
    prm.expected_zmin_mm = 0.7 * range;
    prm.expected_zmax_mm = 1.25 * range;
  }
  return prm;
}

// Room the blur needs around a silhouette: without it a sphere near the border
// or beside another would have its edge profile cut or mixed, which is a
// different condition from the one being measured.
double blur_room_px(const EnvelopeCondition& c) { return 4 * c.blur_sigma_px + 4; }

// With lens distortion the silhouette is no circle about the projected
// centre, so whether a random place fits the frame is decided on its
// distorted rim; nullopt when it does not (or it has no ellipse image).
std::optional<Placed> sphere_at(cv::Point2d px, const EnvelopeCondition& c, const CameraModel& cam, cv::Size size,
                                double range) {
  const cv::Point2d xn = cam.undistort_to_normalized(px);
  cv::Vec3d dir(xn.x, xn.y, 1.0);
  dir /= cv::norm(dir);
  const cv::Vec3d X = dir * range;
  const auto ell = sphere_image_conic(X, c.radius_mm, cam).ellipse();
  if (!ell) return std::nullopt;
  const auto rim = distorted_rim(*ell, cam, 64);
  double minx = 1e9, miny = 1e9, maxx = -1e9, maxy = -1e9;
  for (const auto& p : rim) {
    minx = std::min(minx, p.x), maxx = std::max(maxx, p.x);
    miny = std::min(miny, p.y), maxy = std::max(maxy, p.y);
  }
  const double m = 8 + blur_room_px(c);
  if (minx < m || miny < m || maxx > size.width - 1 - m || maxy > size.height - 1 - m) return std::nullopt;
  Placed p;
  p.X = X;
  p.centre_px = {0.5 * (minx + maxx), 0.5 * (miny + maxy)};
  p.rho = 0.25 * (maxx - minx + maxy - miny);
  return p;
}

// Each sphere must be scored on its own rim: two silhouettes (or one and
// another's occluder, which reaches rho + 40 px out) must not touch.
bool clashes(const Placed& p, const std::vector<Placed>& placed, const EnvelopeCondition& c) {
  const double reach = c.occlusion > 0 ? 2.2 : 1.0;
  for (const Placed& q : placed)
    if (cv::norm(q.centre_px - p.centre_px) < reach * (p.rho + q.rho) + 2 * blur_room_px(c) + 60) return true;
  return false;
}

// The envelope is claimed for the whole frame, corners included, so the
// spheres go to random places rather than a grid. The draws (two for a place,
// one for an occluder's direction once the place is taken) are the
// condition's seed sequence: their order must not change, or every table
// built from a seed changes.
std::vector<Placed> place_spheres(const EnvelopeCondition& c, const CameraModel& cam, cv::Size size, double range,
                                  std::mt19937_64& rng) {
  const int per_frame = c.cluttered ? 1 : c.spheres_per_frame;
  std::vector<Placed> placed;
  for (int attempt = 0; attempt < 200 && static_cast<int>(placed.size()) < per_frame; ++attempt) {
    // The order of these two draws is the compiler's (constructor arguments);
    // the results depend on it, so this line stays exactly as it is.
    const cv::Point2d px(uniform(rng, 0, size.width), uniform(rng, 0, size.height));
    std::optional<Placed> p = sphere_at(px, c, cam, size, range);
    if (!p || clashes(*p, placed, c)) continue;
    if (c.occlusion > 0)
      p->occluder = occluder_for(p->centre_px, p->rho, c.occlusion, uniform(rng, 0, 2 * std::numbers::pi));
    placed.push_back(std::move(*p));
  }
  return placed;
}

// One place that turns a condition and its placed spheres into what the
// renderer draws; frame f gets its own noise seed so frames are independent.
sim::SceneSpec build_scene(const EnvelopeCondition& c, const CameraModel& cam, cv::Size size,
                           const std::vector<Placed>& placed, int f) {
  sim::SceneSpec scene;
  scene.camera = cam;
  scene.size = size;
  scene.look = c.look;
  scene.background = c.background;
  scene.foreground = c.foreground;
  scene.lambert_ambient = c.lambert_ambient;
  scene.blur_sigma_px = c.blur_sigma_px;
  scene.noise.gaussian_sigma = c.noise_sigma;
  scene.nuisance = c.nuisance;
  scene.noise.seed = (c.noise_seed != 0 ? c.noise_seed * 7919 : c.seed * 1000) + static_cast<std::uint64_t>(f) + 1;
  for (const Placed& p : placed) {
    scene.spheres.push_back({p.X, c.radius_mm});
    if (!p.occluder.empty()) scene.occluders.push_back({p.occluder, c.occluder_level});
  }
  if (c.cluttered && !placed.empty()) {
    const Placed& p = placed.front();
    scene.backdrop.image = sim::hall_backdrop(size, static_cast<int>(p.centre_px.y + 0.37 * p.rho), scene.noise.seed);
    scene.backdrop.top_light = c.top_light;
    sim::add_support(scene, p.centre_px, p.rho);
  }
  return scene;
}

// What each method found in one frame, so that all of them see the same image.
struct FrameFinds {
  Measurement pipeline;
  std::vector<cv::Vec3d> plain, peer;
};

// A fresh Pipeline per frame: its tracking (ROIs from the previous frame)
// would otherwise carry spheres that are no longer there, and every frame
// must be a cold measurement of spheres at new places.
FrameFinds measure_frame(const cv::Mat& image, const CameraModel& cam, const PipelineParams& prm, double radius_mm,
                         const PeerMethod& peer) {
  Pipeline pipe(cam, prm);
  Frame frame;
  frame.image = image;
  FrameFinds finds;
  finds.pipeline = pipe.measure(frame);
  finds.plain = plain_opencv_centres(image, cam, radius_mm);
  finds.peer = peer ? peer(image, cam, radius_mm) : std::vector<cv::Vec3d>{};
  return finds;
}

// The other methods report bare 3D centres; a centre further than tol from the
// truth is another sphere (or a false find), not this one's error. < 0: none.
double nearest_error(const std::vector<cv::Vec3d>& found, const cv::Vec3d& X, double tol) {
  double best = -1;
  for (const auto& Y : found) {
    const double d = cv::norm(Y - X);
    if (d < tol && (best < 0 || d < best)) best = d;
  }
  return best;
}

// The bound and the free-rim gate are judged against how much rim was really
// hidden, not the share the condition asked for: the occluder polygon and the
// cluttered cell's seat (its alpha layer) are measured on the true rim.
double hidden_rim_share(const Placed& placed, const cv::Mat& seat, const sim::SphereTruth& t, const CameraModel& cam,
                        cv::Size size) {
  if (placed.occluder.empty() && seat.empty()) return 0;
  int hidden = 0;
  for (const auto& p : distorted_rim(t.ellipse_undistorted, cam, 720)) {
    const cv::Point q(cvRound(p.x), cvRound(p.y));
    hidden += !placed.occluder.empty() ? inside_convex(placed.occluder, p)
                                       : q.inside(cv::Rect({0, 0}, size)) && seat.at<float>(q) > 0.5f;
  }
  return hidden / 720.0;
}

// The pipeline reports spheres in its own order; the one scored against this
// truth is the one whose corrected centre is nearest its true projection,
// within half the image radius (further off it is not this sphere).
const SphereResult* matching_result(const Measurement& m, const sim::SphereTruth& t, double image_radius_px) {
  const SphereResult* best = nullptr;
  double bd = 0.5 * image_radius_px;
  for (const SphereResult& r : m.spheres) {
    // A sphere rejected before its fit reports the segmentation's circle in
    // the raw frame's (distorted) pixels (SphereResult::ellipse): compared
    // there, or a clipped sphere near a corner counted as not found.
    const double d = cv::norm(r.center_px - (r.fitted() ? t.projected_center_px : t.projected_center_distorted_px));
    if (d < bd) bd = d, best = &r;
  }
  return best;
}

// The Cramer-Rao bound says how good any method could be on this sphere's
// scene (its levels, noise, blur, size and hidden rim), the yardstick the
// measured errors are read against.
double cramer_rao_rms_3d(const EnvelopeCondition& c, const SphereOutcome& o, const CameraModel& cam) {
  EdgeBoundSpec b;
  const bool backlit = c.look == sim::Look::backlit;
  b.background = backlit ? c.foreground : c.background;
  b.sphere_level = backlit ? c.background : c.foreground;
  b.ambient = c.look == sim::Look::lambert ? c.lambert_ambient : 1.0;
  b.noise = c.noise_sigma;
  b.blur_sigma_px = c.blur_sigma_px;
  b.rho_px = o.image_radius_px;
  b.hidden_share = o.hidden_fraction;
  return sphere_bound(b, o.range_mm, cam.fx).rms_3d_mm;
}

// One sphere's line of the tables: the pipeline's error and reported sigma
// against the renderer's truth, beside the bound and the other methods.
SphereOutcome score_sphere(const EnvelopeCondition& c, const CameraModel& cam, cv::Size size, const Placed& placed,
                           const cv::Mat& seat, const sim::SphereTruth& t, const FrameFinds& finds, bool with_peer) {
  SphereOutcome o;
  o.range_mm = cv::norm(t.center_mm);
  o.image_radius_px = 0.5 * (t.ellipse_undistorted.a + t.ellipse_undistorted.b);
  o.hidden_fraction = hidden_rim_share(placed, seat, t, cam, size);
  if (const SphereResult* best = matching_result(finds.pipeline, t, o.image_radius_px)) {
    o.found = true;
    o.valid = best->valid;
    o.reason = best->reason;
    o.free_rim = best->free_rim;
    if (best->valid) {
      o.error_mm = best->position_mm - t.center_mm;
      o.sigma_mm = best->sigma_mm;
      o.error_px = best->center_px - t.projected_center_px;
      o.sigma_px = best->sigma_px;
      o.error_3d_mm = cv::norm(o.error_mm);
    }
  }
  o.bound_3d_mm = cramer_rao_rms_3d(c, o, cam);
  o.opencv_error_3d_mm = nearest_error(finds.plain, t.center_mm, c.radius_mm);
  if (with_peer) o.peer_error_3d_mm = nearest_error(finds.peer, t.center_mm, c.radius_mm);
  return o;
}

}  // namespace

std::vector<cv::Point2d> occluder_for(cv::Point2d c, double rho, double share, double dir) {
  const cv::Point2d n(std::cos(dir), std::sin(dir)), t(-n.y, n.x);
  const double near = rho * std::cos(std::numbers::pi * share), far = rho + 40, half = rho + 40;
  return {c + n * near - t * half, c + n * far - t * half, c + n * far + t * half, c + n * near + t * half};
}

EnvelopeStats summarise(const std::vector<SphereOutcome>& spheres) {
  EnvelopeStats s;
  double sum = 0, sq = 0, nsq = 0, nsq_px = 0, bound = 0, cv_sum = 0, peer_sum = 0;
  int nn = 0, nn_px = 0, within = 0;
  for (const SphereOutcome& o : spheres) {
    ++s.spheres;
    s.found += o.found;
    bound += o.bound_3d_mm;
    if (o.opencv_error_3d_mm >= 0) {
      ++s.opencv_found;
      cv_sum += o.opencv_error_3d_mm;
      s.opencv_max_3d_mm = std::max(s.opencv_max_3d_mm, o.opencv_error_3d_mm);
    }
    if (o.peer_error_3d_mm >= 0) {
      ++s.peer_found;
      peer_sum += o.peer_error_3d_mm;
      s.peer_max_3d_mm = std::max(s.peer_max_3d_mm, o.peer_error_3d_mm);
    }
    if (!o.valid) continue;
    ++s.valid;
    sum += o.error_3d_mm;
    sq += o.error_3d_mm * o.error_3d_mm;
    s.max_3d_mm = std::max(s.max_3d_mm, o.error_3d_mm);
    for (int k = 0; k < 3; ++k) {
      if (!(o.sigma_mm[k] > 0)) continue;
      const double z = o.error_mm[k] / o.sigma_mm[k];
      nsq += z * z;
      within += std::abs(z) <= 3;
      ++nn;
    }
    for (double z : {o.error_px.x / o.sigma_px.x, o.error_px.y / o.sigma_px.y})
      if (std::isfinite(z)) {
        nsq_px += z * z;
        ++nn_px;
      }
  }
  if (s.valid) {
    s.mean_3d_mm = sum / s.valid;
    s.rms_3d_mm = std::sqrt(sq / s.valid);
  }
  if (s.spheres) s.bound_3d_mm = bound / s.spheres;
  if (nn) {
    s.norm_rms = std::sqrt(nsq / nn);
    s.within_3sigma = static_cast<double>(within) / nn;
  }
  if (nn_px) s.norm_rms_px = std::sqrt(nsq_px / nn_px);
  if (s.opencv_found) s.opencv_mean_3d_mm = cv_sum / s.opencv_found;
  if (s.peer_found) s.peer_mean_3d_mm = peer_sum / s.peer_found;
  return s;
}

EnvelopeRun run_envelope_condition(const EnvelopeCondition& c, const PipelineParams* params, const PeerMethod& peer) {
  EnvelopeRun run;
  run.condition = c;
  const CameraModel cam = sim::paper_camera();
  const cv::Size size = cam.image_size.value_or(cv::Size(2592, 1944));
  std::mt19937_64 rng(c.seed * 0x9E3779B97F4A7C15ULL + 12345);
  const double range = range_for_radius(c.image_radius_px, cam.fx, c.radius_mm);
  const PipelineParams prm = condition_params(c, params, range);
  for (int f = 0; f < c.frames; ++f) {
    const std::vector<Placed> placed = place_spheres(c, cam, size, range, rng);
    const sim::SceneSpec scene = build_scene(c, cam, size, placed, f);
    const sim::RenderedFrame rendered = sim::render_spheres(scene);
    const FrameFinds finds = measure_frame(rendered.image, cam, prm, c.radius_mm, peer);
    for (std::size_t i = 0; i < placed.size(); ++i)
      run.spheres.push_back(score_sphere(c, cam, size, placed[i], scene.backdrop.occluder_alpha, rendered.truth[i],
                                         finds, static_cast<bool>(peer)));
  }
  run.stats = summarise(run.spheres);
  return run;
}

std::vector<EnvelopeCondition> envelope_conditions() {
  std::vector<EnvelopeCondition> v;
  const auto add = [&](std::string name, std::string axis, double value, auto&& edit) {
    EnvelopeCondition c;
    c.name = std::move(name);
    c.axis = std::move(axis);
    c.axis_value = value;
    c.seed = 100 + v.size();
    edit(c);
    v.push_back(c);
  };
  add("nominal (blur 1, C 180, noise 2, rho 60)", "nominal", 0, [](EnvelopeCondition&) {});
  for (double s : {0.5, 2.0, 3.0, 4.0})
    add("blur " + std::to_string(s).substr(0, 3) + " px", "blur", s,
        [s](EnvelopeCondition& c) { c.blur_sigma_px = s; });
  for (double k : {10.0, 25.0, 50.0, 100.0, 235.0})
    add("contrast " + std::to_string(int(k)), "contrast", k, [k](EnvelopeCondition& c) {
      c.background = k > 200 ? 10 : 20;
      c.foreground = c.background + k;
    });
  add("backlit, contrast 50", "contrast", 50, [](EnvelopeCondition& c) {
    c.look = sim::Look::backlit;
    c.foreground = 70;
  });
  add("backlit, contrast 180", "look", 1, [](EnvelopeCondition& c) { c.look = sim::Look::backlit; });
  add("saturated (sphere 320, clipped at 255)", "look", 2, [](EnvelopeCondition& c) { c.foreground = 320; });
  for (double n : {1.0, 4.0, 6.0, 10.0})
    add("noise " + std::to_string(int(n)), "noise", n, [n](EnvelopeCondition& c) { c.noise_sigma = n; });
  // A 28 mm ball at 10 px is 3.2 m away, where its 1 sigma (~1 mm) exceeds
  // the default sphere.max_sigma_mm and it is rightly "too uncertain": the
  // 10 px row images a 14 mm ball at the 20 px row's range (1.6 m) instead.
  // tests/eval/test_envelope.cpp measures the 28 mm ball there too.
  for (double r : {10.0, 20.0, 40.0, 120.0, 250.0, 400.0})
    add("image radius " + std::to_string(int(r)) + " px" + (r < 15 ? " (14 mm ball)" : ""), "radius", r,
        [r](EnvelopeCondition& c) {
          if (r < 15) c.radius_mm = 7;
          c.image_radius_px = r;
          c.spheres_per_frame = r > 200 ? 1 : (r > 100 ? 2 : 4);
          c.frames = r > 200 ? 8 : 6;
        });
  for (double a : {0.2, 0.6})
    add("Lambert, limb at " + std::to_string(int(100 * a)) + " %", "look", 3 + a, [a](EnvelopeCondition& c) {
      c.look = sim::Look::lambert;
      c.lambert_ambient = a;
    });
  add("highlight 255 + vignetting 0.35 + gradient", "look", 4, [](EnvelopeCondition& c) {
    c.nuisance.highlight_level = 255;
    c.nuisance.vignetting_corner = 0.35;
    c.nuisance.gradient_x = 0.3;
    c.nuisance.gradient_y = -0.2;
  });
  add("dust speck 3 px on the rim", "look", 5, [](EnvelopeCondition& c) { c.nuisance.dust_radius_px = 3; });
  add("occluded 20 % (dark object)", "occlusion", 0.2, [](EnvelopeCondition& c) { c.occlusion = 0.2; });
  add("occluded 38 % (dark object)", "occlusion", 0.38, [](EnvelopeCondition& c) { c.occlusion = 0.38; });
  add("occluded 30 % (object brighter than background)", "occlusion", 0.3, [](EnvelopeCondition& c) {
    c.occlusion = 0.3;
    c.occluder_level = 70;
  });
  add("occluded 50 % (must be invalid)", "occlusion", 0.5, [](EnvelopeCondition& c) { c.occlusion = 0.5; });
  // Cluttered cells (issue #16): one sphere a frame, so more frames.
  const auto cell = [](EnvelopeCondition& c) {
    c.cluttered = true;
    c.background = 70;  // the wall's mean grey, for the bound column
    c.foreground = 210;
    c.frames = 12;
  };
  add("cluttered cell: brick wall, bright floor, seat, top light", "clutter", 0, cell);
  add("cluttered cell, blur 2 px", "clutter", 2, [&](EnvelopeCondition& c) {
    cell(c);
    c.blur_sigma_px = 2;
  });
  add("cluttered cell, image radius 150 px", "clutter", 150, [&](EnvelopeCondition& c) {
    cell(c);
    c.image_radius_px = 150;
  });
  // The envelope's end (issue #11: up to 40 % of the rim hidden), last so that
  // the rows above keep their seeds.
  add("occluded 40 % (dark object, the envelope's end)", "occlusion", 0.4,
      [](EnvelopeCondition& c) { c.occlusion = 0.4; });
  return v;
}

}  // namespace sphered::eval
