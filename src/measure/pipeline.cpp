#include "measure/pipeline.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numbers>
#include <span>
#include <tuple>
#include <utility>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "measure/uncertainty.hpp"

namespace sphered {

std::pair<double, double> expected_image_radius_px(const CameraModel& cam, double R, double zmin, double zmax) {
  if (!(zmax > 0) || !(R > 0)) return {0, 0};
  zmin = std::max(zmin, 1.01 * R);
  zmax = std::max(zmax, zmin);
  const double fmin = std::min(cam.fx, cam.fy), fmax = std::max(cam.fx, cam.fy);
  // The farthest a frame point lies from the principal point, as an angle off
  // the axis: the image of a sphere stretches radially by up to 1 / cos there.
  const double w = cam.image_size ? cam.image_size->width : 2 * cam.cx;
  const double h = cam.image_size ? cam.image_size->height : 2 * cam.cy;
  const double dx = std::max(cam.cx, w - cam.cx) / cam.fx, dy = std::max(cam.cy, h - cam.cy) / cam.fy;
  const double cos_max = 1 / std::sqrt(1 + dx * dx + dy * dy);
  // Tangential semi-axis ~ f R / sqrt(z^2 - R^2) (least), radial ~ that / cos.
  // The margin (0.8, 1.25) covers lens distortion of ordinary industrial lenses
  // (the paper camera's shrinks the corners by ~12 %) and the coarse radius.
  const double lo = 0.8 * fmin * R / std::sqrt(zmax * zmax - R * R);
  const double hi = 1.25 * fmax * R / std::sqrt(zmin * zmin - R * R) / cos_max;
  return {lo, hi};
}

Pipeline::Pipeline(CameraModel camera, PipelineParams params)
    : camera_(std::move(camera)),
      params_(std::move(params)),
      edges_(params_.edges),
      ids_(IdentifyParams{params_.targets, params_.radius_mm}) {
  if (params_.profile_refine) warm_up_profile_tables();
  params_.segment.edge_min_contrast = params_.edges.min_contrast;
  std::tie(params_.segment.expected_min_radius_px, params_.segment.expected_max_radius_px) =
      expected_image_radius_px(camera_, params_.radius_mm, params_.expected_zmin_mm, params_.expected_zmax_mm);
  if (camera_.image_size) {
    table_ = UndistortTable(camera_, *camera_.image_size);
    table_size_ = *camera_.image_size;
  }
}

namespace {

// Of n angles sorted ascending (angle(i), radians), the largest gap between
// neighbours around the circle: the index of the angle that ends it, and its
// size.
template <class Angle>
std::pair<std::size_t, double> largest_gap(std::size_t n, Angle angle) {
  if (n == 0) return {0, 0.0};
  std::size_t end = 0;
  double gap = angle(0) + 2 * std::numbers::pi - angle(n - 1);
  for (std::size_t i = 1; i < n; ++i)
    if (angle(i) - angle(i - 1) > gap) gap = angle(i) - angle(i - 1), end = i;
  return {end, gap};
}

// Split-arc consistency of a partial-rim solution: the arc's two halves solved
// on their own (tangent rays, three parameters) must agree within their own
// sigmas. Texture behind the rim biases edge points over tens of px; those
// biases fall into the fit's low-order modes and never show in its residuals,
// but the halves see different pieces of them. Returns the Birge ratio
// chi^2 / 3 of the halves' disagreement (>= 0), or -1 when it cannot be formed.
double split_arc_ratio(std::span<const cv::Point2d> pts, const CameraModel& cam, double radius_mm, const cv::Vec3d& X,
                       double corr_points) {
  if (pts.size() < 24) return -1;
  const cv::Point2d c = cam.project(X);
  std::vector<std::pair<double, std::size_t>> ang(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) ang[i] = {std::atan2(pts[i].y - c.y, pts[i].x - c.x), i};
  std::sort(ang.begin(), ang.end());
  // The arc starts after the largest angular gap (the hidden part).
  const std::size_t start = largest_gap(ang.size(), [&](std::size_t i) { return ang[i].first; }).first;
  std::vector<cv::Point2d> h1, h2;
  for (std::size_t k = 0; k < ang.size(); ++k)
    (k < ang.size() / 2 ? h1 : h2).push_back(pts[ang[(start + k) % ang.size()].second]);
  const SphereSolution s1 = solve_sphere_tangent(h1, cam, radius_mm, X),
                       s2 = solve_sphere_tangent(h2, cam, radius_mm, X);
  if (!s1.ok || !s2.ok) return -1;
  const SphereSigma g1 = tangent_sphere_sigma(h1, cam, radius_mm, s1.position_mm, corr_points);
  const SphereSigma g2 = tangent_sphere_sigma(h2, cam, radius_mm, s2.position_mm, corr_points);
  if (!g1.ok || !g2.ok) return -1;
  const cv::Matx33d C = g1.cov_mm + g2.cov_mm;
  const cv::Vec3d d = s1.position_mm - s2.position_mm;
  cv::Matx33d Ci;
  if (cv::invert(C, Ci, cv::DECOMP_CHOLESKY) == 0) return -1;
  return (d.t() * Ci * d)(0) / 3.0;
}

std::string size_text(cv::Size s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

// The ellipse a sphere at X would project to, compared with the fitted one:
// a blob that is not a sphere (reflection, two spheres merged, a hole) gives an
// ellipse whose aspect ratio no sphere at that position could have.
double shape_error_px(const Ellipse& fitted, const cv::Vec3d& X, double radius_mm, const CameraModel& cam) {
  const auto predicted = sphere_image_conic(X, radius_mm, cam).ellipse();
  if (!predicted) return std::numeric_limits<double>::infinity();
  return std::max(std::abs(predicted->a - fitted.a), std::abs(predicted->b - fitted.b));
}

// On a free arc (partial occlusion) the ellipse's two shape parameters are
// poorly held, so its axes say little about the shape: there the test is the
// RMS distance (first order, value over gradient) of the free arc's edge
// points from the silhouette a sphere at the solved position has.
double arc_shape_error_px(std::span<const cv::Point2d> pts, const cv::Vec3d& X, double radius_mm,
                          const CameraModel& cam) {
  const auto predicted = sphere_image_conic(X, radius_mm, cam).ellipse();
  if (!predicted || pts.empty()) return std::numeric_limits<double>::infinity();
  const Conic q = conic_from_ellipse(*predicted);
  double ss = 0;
  for (const cv::Point2d& p : pts) {
    const double v = q.A * p.x * p.x + q.B * p.x * p.y + q.C * p.y * p.y + q.D * p.x + q.E * p.y + q.F;
    const double gx = 2 * q.A * p.x + q.B * p.y + q.D, gy = q.B * p.x + 2 * q.C * p.y + q.E;
    const double g = std::hypot(gx, gy);
    const double d = g > 0 ? v / g : std::numeric_limits<double>::infinity();
    ss += d * d;
  }
  return std::sqrt(ss / static_cast<double>(pts.size()));
}

}  // namespace

namespace {

// The candidate band (traced, or from the tracker's contour), thinned when
// long. The profile's look decision wants every band pixel; once the look is
// known (tracked blob) the full band is not needed.
void build_band(const cv::Mat& gray, const Blob& blob, const PipelineParams& params, BlobScratch& s) {
  s.band_full.clear();
  if (!blob.contour.empty())
    band_from_contour(blob.contour, blob.roi, params.band_half_width_px, s.band, s.segment);
  else
    boundary_band(gray, blob, params.band_half_width_px, s.band, s.segment);
  if (params.max_candidates > 0 && static_cast<int>(s.band.size()) > params.max_candidates) {
    if (params.profile_refine && blob.shade_weight < 0) s.band_full = s.band;
    thin_band(s.band, params.max_candidates);
  }
}

// Impulses: saturated pixels far from their 3x3 median, in a copy of the ROI
// (s.roi_clean). Each is replaced by the mean of its clean neighbours (3x3,
// else 5x5): on a smooth (blurred) edge the mean of symmetric neighbours is
// the centre value, where a median of a corrupted neighbourhood would be
// biased toward one side.
void clean_impulses(const cv::Mat& roi, double impulse_threshold, BlobScratch& s) {
  roi.copyTo(s.roi_clean);
  cv::medianBlur(roi, s.roi_median, 3);
  const int thr = static_cast<int>(impulse_threshold);
  s.impulse.create(roi.size(), CV_8UC1);
  for (int y = 0; y < roi.rows; ++y) {
    const std::uint8_t* c = roi.ptr<std::uint8_t>(y);
    const std::uint8_t* md = s.roi_median.ptr<std::uint8_t>(y);
    std::uint8_t* f = s.impulse.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) f[x] = (c[x] == 0 || c[x] == 255) && std::abs(int(c[x]) - int(md[x])) > thr;
  }
  // A saturated plateau is not an impulse: on the rim of a sphere clipped at
  // 255 (or a background clipped at 255 behind a backlit one) the saturated
  // pixels next to the edge differ from their 3x3 median as much as salt does,
  // and replacing them moved the silhouette by ~0.5 px. Impulses are isolated:
  // at 10 % salt a 5 x 5 neighbourhood holds 2.4 others on average, and 8 or
  // more with probability ~1e-3; a plateau's rim pixel has at least 8.
  for (int y = 0; y < roi.rows; ++y) {
    std::uint8_t* f = s.impulse.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) {
      if (!f[x]) continue;
      const std::uint8_t v = roi.at<std::uint8_t>(y, x);
      int same = 0;
      for (int yy = std::max(0, y - 2); yy <= std::min(roi.rows - 1, y + 2); ++yy) {
        const std::uint8_t* row = roi.ptr<std::uint8_t>(yy);
        for (int xx = std::max(0, x - 2); xx <= std::min(roi.cols - 1, x + 2); ++xx) same += row[xx] == v;
      }
      if (same - 1 >= 8) f[x] = 0;
    }
  }
  for (int y = 0; y < roi.rows; ++y) {
    const std::uint8_t* f = s.impulse.ptr<std::uint8_t>(y);
    std::uint8_t* dst = s.roi_clean.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) {
      if (!f[x]) continue;
      int replaced = -1;
      for (int r = 1; r <= 2 && replaced < 0; ++r) {
        int sum = 0, n = 0;
        for (int dy = -r; dy <= r; ++dy) {
          const int yy = y + dy;
          if (yy < 0 || yy >= roi.rows) continue;
          const std::uint8_t* fr = s.impulse.ptr<std::uint8_t>(yy);
          const std::uint8_t* vr = roi.ptr<std::uint8_t>(yy);
          for (int dx = -r; dx <= r; ++dx) {
            const int xx = x + dx;
            if (xx < 0 || xx >= roi.cols || fr[xx]) continue;
            sum += vr[xx];
            ++n;
          }
        }
        if (n >= 3) replaced = (sum + n / 2) / n;
      }
      dst[x] = static_cast<std::uint8_t>(replaced >= 0 ? replaced : s.roi_median.at<std::uint8_t>(y, x));
    }
  }
}

// An edge-search rim with less of its circumference than this having a
// sphere edge is a partial rim. A whole rim reads 0.996-1.0 (the rays'
// sampling); 0.99 is the first share that is not the sampling's.
constexpr double kPartialRimShare = 0.99;

// The free share is estimated to about a pixel of rim at each junction
// (arc_select.cpp, hidden_share): at 60 % free it read 59.0-60.4 %. A rim
// with sphere.min_free_rim free must pass, so the test allows this much below
// it; there the free arc's sigma still holds (58 % free: |error|/sigma RMS
// 0.92-0.97 over 12 noise draws, docs/accuracy.md).
constexpr double kFreeShareResolution = 0.025;

// The edge operator's curvature terms are first order in (window / radius):
// on a disc of under ~2.7 half-widths of the wider (N + 2) window they no
// longer hold, and the rim reads too large. Measured at blur 1 px with the
// 7 x 7 / 9 x 9 pair (|error|/sigma RMS by image radius, sphere.max_sigma_mm
// lifted): 10-12 px 2.4-3.1 with the range 2.3 sigma short on average, 12-12.5
// px 1.28, 12.5-13 px 0.56, 12-15 px 0.97. Below it the size comes from the
// profile fit alone (BlobFit::small_disc: the blurred disc's exact step,
// refine_profile), without the profile stage the sphere is rejected.
constexpr double kMinRadiusPerHalfWindow = 2.7;
// Blur moves the switch too: the operator's curvature terms are first order in
// blur / radius as well, and with the wider windows of the defocus levels the
// Zernike size still read too large above the window rule (range mean error /
// sigma, |error|/sigma RMS: blur 2 px at 18-22 px -1.30, 1.43; blur 3 px at
// 32-40 px -0.82, 1.31). Below kMinRadiusPerBlur edge sigmas (the edge's
// width, pixel included) the size is the profile's too: there -0.01, 0.99
// and -0.16, 1.03. Where the profile cannot size such a sphere it keeps the
// Zernike size (it did before); only below the window rule is it rejected.
constexpr double kMinRadiusPerBlur = 12.0;
double window_min_radius_px(const zernike::EdgeStats& e) { return kMinRadiusPerHalfWindow * 0.5 * (e.window_px + 2); }
double small_disc_radius_px(const zernike::EdgeStats& e) {
  return std::max(window_min_radius_px(e), kMinRadiusPerBlur * e.edge_width_px / std::sqrt(3.0));
}
// The profile's size at blur 1 px over 144 spheres per set (sphere.max_sigma_mm lifted),
// |error|/sigma RMS 3D / centre px: 9-11.5 px 0.99 / 1.29, 10-12.5 px 1.05 /
// 1.27, 11-14 px 0.93 / 0.99 - but 8-10 px 1.01 / 2.2: the centre there is
// biased by a few hundredths of a px and its sigma no longer holds. Smaller
// images are rejected.
constexpr double kMinImageRadiusPx = 9.0;

// Below this share of its band's candidates accepted, an edge-search blob's
// first window is not trusted to have estimated the width (detect_edges).
constexpr double kSparseBandShare = 0.1;

// The edge points of the band into s.edge_pts (full-image coordinates), on
// the impulse-cleaned ROI when `cleaned`. The window pair follows the edge
// width (EdgeDetector::level_for_width): a tracked blob starts at the level
// of last frame's width, a new one at the 7x7 / 9x9 pair; when this frame's
// estimate asks for another level (or sits at the widest width the level's
// model covers) the band is measured again there, each level at most once.
// PipelineParams::defocus none keeps the 7x7 / 9x9 pair.
zernike::EdgeStats detect_edges(const cv::Mat& gray, const Blob& blob, bool cleaned, const zernike::EdgeDetector& edges,
                                const PipelineParams& params, BlobScratch& s) {
  using zernike::EdgeDetector;
  const EdgeDetector::WidthSeed seed{blob.width_var_r, blob.width_var_q};
  const bool seeded = blob.width_var_r >= 0 && blob.width_var_q >= 0;
  // Candidates and results shift by the cleaned ROI's origin.
  if (cleaned) {
    s.band_local.resize(s.band.size());
    for (std::size_t i = 0; i < s.band.size(); ++i) s.band_local[i] = s.band[i] - blob.roi.tl();
  }
  const cv::Mat& img = cleaned ? s.roi_clean : gray;
  const std::vector<cv::Point>& cands = cleaned ? s.band_local : s.band;
  const bool adapt = params.defocus != DefocusMethod::none;
  int level = seeded && adapt ? edges.level_for_width(blob.width_var_r) : 0;
  const auto run = [&](int lv, const EdgeDetector::WidthSeed* sd) {
    s.edge_pts.clear();
    return edges.detect(img, cands, s.edge_pts, sd, s.edges, lv);
  };
  const auto to_full = [&]() {
    if (cleaned)
      for (auto& e : s.edge_pts) {
        e.x += blob.roi.x;
        e.y += blob.roi.y;
      }
  };
  zernike::EdgeStats st = run(level, seeded && level == edges.level_for_width(blob.width_var_r) ? &seed : nullptr);
  if (!adapt || !st.width_estimated) {
    to_full();
    return st;
  }
  // The next level: the one the width asks for; one up when the estimate sits
  // at the level's limit, or when the level lost the sphere (too few points:
  // under heavy blur the 7x7 / 9x9 estimate of the width itself falls short).
  const auto wanted = [&](const zernike::EdgeStats& r, int lv) {
    int n = edges.level_for_width(r.width_var_r);
    if (EdgeDetector::width_at_limit(r, lv) || r.accepted < params.fit.min_points) n = std::max(n, lv + 1);
    return std::min(n, EdgeDetector::kWindowLevels - 1);
  };
  int next = wanted(st, level);
  // A partial rim from the edge search (a cluttered cell) whose window kept
  // under a tenth of its band: there the width estimate rests on the few
  // points a too-narrow window accepts and falls short (a 2 px blur read as
  // 2.7 px of ramp instead of 3.3, the size then 0.4 px off). The next level
  // is tried too, and the one that keeps more of the rim measures it.
  bool probe = false;
  if (next == level && blob.from_edges && level + 1 < EdgeDetector::kWindowLevels &&
      st.accepted < kSparseBandShare * st.candidates) {
    next = level + 1;
    probe = true;
  }
  std::array<bool, EdgeDetector::kWindowLevels> tried{};
  tried[static_cast<std::size_t>(level)] = true;
  zernike::EdgeStats best = st;  // the level that kept the most points, should a later one lose them
  std::vector<zernike::EdgePoint>& kept = s.edge_pts_alt;
  for (;;) {
    if (next == level || tried[static_cast<std::size_t>(next)]) break;
    if (st.accepted >= best.accepted) {
      best = st;
      kept.swap(s.edge_pts);
    }
    level = next;
    tried[static_cast<std::size_t>(level)] = true;
    st = run(level, nullptr);  // last frame's width belongs to another level
    if (!st.width_estimated) break;
    next = wanted(st, level);
  }
  if ((st.accepted < params.fit.min_points || probe) && best.accepted > st.accepted) {
    st = best;
    s.edge_pts.swap(kept);
  }
  to_full();
  return st;
}

// Stage 4b: the look decision (unless the blob carries it) and, for a
// shaded sphere, the size from the wide profile fit, applied with the
// decision's weight (ProfileFit::weight: 0 flat .. 1 shaded, blended near the
// threshold so an unclear look cannot make the size jump). The decision is
// taken on the wide fit too: within the +-4.5 px of the band a shaded limb
// and a blurred step differ too little (ambient 0.6-0.8, noise 2: limb_z 2-6,
// the Zernike size already 0.1-0.2 px off), deeper the limb's sqrt rise is
// unmistakable. Every ROI pixel within reach of the silhouette enters: the
// limb ramp inside carries most of the size information (its Cramer-Rao
// bound keeps falling past 0.5 rho), so the reach inside is 0.4 rho, where
// the four-term limb model is still good to 1e-4 of the ramp, capped at
// 24 px for cost (at 250 mm that leaves the bound at 0.0022 px instead of
// 0.0020; tools/accuracy-report/profile_crb.py). Outside there is only
// background once past the blur: as far as the ROI has it (its margin less
// 3 px of blur), at most the inner reach.
// A blob level at or beyond this (or 255 minus it) is a clipped level: its
// noise, and with a step beyond the headroom the edge itself, is cut at 255.
constexpr double kSaturatedLevel = 250;
// A clipped step whose unclipped level (fitted to the censored profile)
// reaches beyond this is cut beyond the headroom: the size is then an
// extrapolation (0.08 mm off at 298, 0.29 mm at 430, residuals clean) and the
// sphere is invalid. A sphere that only touches 255 reads 252-255 (ten frames of
// tests/measure/test_envelope_edges.cpp); 7 levels over 255 are about 3 % of
// the step, where the size error is within the scene's bound.
constexpr double kClipHeadroom = 262;
// A clipped sphere whose limb term is more significant than this (and not
// conclusive, weight < 1) has an unclear look (refine_profile).
constexpr double kClippedLimbZFlat = 6;

// Whether the sphere's edge is clipped at 255 (or 0): a blob level at the
// clipped level, or more than kClippedBandShare of the band's pixels at 0 or
// 255. The blob levels alone miss it where they are medians of steps read
// under blur (an edge-search blob of a backlit sphere before a clipped
// background read 249: measured as a plain step, 1.2 mm off at 20 sigma).
constexpr double kClippedBandShare = 0.1;
bool edge_clipped(const cv::Mat& src, cv::Point origin, const Blob& blob, const BlobScratch& s) {
  if (std::max(blob.level_in, blob.level_out) >= kSaturatedLevel ||
      std::min(blob.level_in, blob.level_out) <= 255 - kSaturatedLevel)
    return true;
  const std::vector<cv::Point>& band = s.band_full.empty() ? s.band : s.band_full;
  std::size_t n = 0, clipped = 0;
  for (const cv::Point& p : band) {
    const cv::Point q = p - origin;
    if (q.x < 0 || q.y < 0 || q.x >= src.cols || q.y >= src.rows) continue;
    const std::uint8_t v = src.at<std::uint8_t>(q);
    ++n;
    clipped += v == 0 || v == 255;
  }
  return n > 0 && static_cast<double>(clipped) > kClippedBandShare * static_cast<double>(n);
}

// The wide profile fit's reach inside and outside the silhouette of image
// radius rho (the rule above): inside 0.4 rho (or edges.profile_reach_px),
// either way held to 0.6 rho, where the model ends (the 6 px floor would pass
// it below rho = 10 px); outside as far as the ROI has background.
std::pair<double, double> profile_reach(const Blob& blob, double rho, const PipelineParams& params) {
  const double margin = 0.5 * std::min(blob.roi.width, blob.roi.height) - blob.radius_px - 3.0;
  const double reach_in =
      std::min(params.profile_reach_px > 0 ? params.profile_reach_px : std::clamp(0.4 * rho, 6.0, 24.0), 0.6 * rho);
  return {reach_in, std::min(std::max(margin, 4.0), reach_in)};
}

// The edge width the wide profile fit measured (px^2, as
// EdgeStats::width_var_r): its limb model's blur for a shaded sphere, the
// plain step's otherwise.
double profile_blur_var(const ProfileFit& f, double shade_weight) {
  const double sg = shade_weight >= 0.5 ? f.sigma_px : f.step_sigma_px;
  return sg * sg + zernike::kPixelVariance;
}

// Whether the edge operator's width estimate failed against the profile's
// (var, px^2): the blur beyond what its level's model covers, or collapsed
// to under a quarter of the profile's. A clear failure only: near a level's
// hand-over the two differ by their noise and by a highlight the profile pools.
bool width_failed(const zernike::EdgeStats& st, double var) {
  return std::sqrt(var) > zernike::EdgeDetector::kModelWidthPerHalfWindow * 0.5 * st.window_px ||
         st.width_var_r < 0.25 * var;
}

// Whether a profile width var (px^2) asks for a wider window level than the
// one st was measured at, the operator's estimate having clearly failed.
bool needs_wider_level(const zernike::EdgeStats& st, double var, const zernike::EdgeDetector& edges) {
  return edges.level_for_width(var) > zernike::EdgeDetector::level_of_window(st.window_px) && width_failed(st, var);
}

// The plain step fitted again over the edge's own reach (3 blur sigmas
// sigma_px and 2 px inside, within the wide fit's reach_in / reach_out):
// what lies deeper, a highlight, is not the step's.
ProfileFit near_step_fit(const cv::Mat& src, cv::Point origin, const Blob& blob, const Ellipse& e,
                         const UndistortTable& table, double reach_in, double reach_out, double sigma_px,
                         bool saturated, BlobScratch& s) {
  const double reach = std::min(reach_in, std::max(4.0, 3 * sigma_px + 2));
  return fit_silhouette_profile(src, origin, blob.roi, e, table, reach, std::min(reach_out, reach), s.profile, true,
                                saturated);
}

// Whether the profile f (of look weight w) asks for a wider window level than
// the one out's edges were measured at, the operator's estimate having
// clearly failed (width_failed); var: the profile's width.
bool wider_level(const BlobFit& out, const ProfileFit& f, double w, const zernike::EdgeDetector& edges,
                 const PipelineParams& params, double& var) {
  // Not f.step_ok: a step 1.5 px off the ellipse (that test's limit) is just
  // what a collapsed width leaves; its blur is still measured.
  // Nor for a blob that is no ellipse (a sphere merged with an occluder of
  // its own polarity): its profile is no edge's, and the residual gate names it.
  const double sg = w >= 0.5 ? f.sigma_px : f.step_sigma_px;
  if (params.defocus == DefocusMethod::none || !(sg > 0.3) || !std::isfinite(sg) || out.edges.window_px <= 0 ||
      out.fit.structure_rms_px > params.max_fit_rms_px)
    return false;
  var = profile_blur_var(f, w);
  return needs_wider_level(out.edges, var, edges);
}

// The blob measured again from the profile's width var (px^2).
Blob widened_blob(const Blob& blob, double var) {
  Blob b = blob;
  b.width_var_r = b.width_var_q = var;
  return b;
}

constexpr int kDirs = 72;  // directions about the centre for the partial-rim masks (profile_refine's skip_dirs)

// Directions (about the fit's centre, undistorted) whose rim holds an edge
// point the fit excluded, or no inlier at all: where the rim is not the
// sphere's (an occluder's chord, a junction) or not seen.
std::array<std::uint8_t, kDirs> rim_gap_dirs(const BlobScratch& s, const EllipseFit& fit, bool unseen_only = false) {
  const Ellipse& e = fit.ellipse;
  std::array<std::uint8_t, kDirs> seen{}, raw{};
  for (std::size_t i = 0; i < s.undist_pts.size() && i < fit.inlier_mask.size(); ++i)
    if (std::isfinite(s.undist_pts[i].x)) {
      const double t = std::atan2(s.undist_pts[i].y - e.cy, s.undist_pts[i].x - e.cx);
      const auto k = static_cast<std::size_t>(
          std::clamp(static_cast<int>((t + std::numbers::pi) / (2 * std::numbers::pi) * kDirs), 0, kDirs - 1));
      (fit.inlier_mask[i] ? seen : raw)[k] = 1;
    }
  if (unseen_only) raw.fill(0);
  for (int k = 0; k < kDirs; ++k) raw[static_cast<std::size_t>(k)] |= !seen[static_cast<std::size_t>(k)];
  return raw;
}

// A gap in the inliers' directions of at least this many directions (30
// degrees) and this much arc is a partial rim (fit_blob): under it, the
// spacing of the edge points on a small image (one per px of rim: 5 degrees
// are 0.9 px at rho 10) and points lost to impulse noise (salt and pepper at
// 20 %: gaps of 4-5 directions).
constexpr int kMinGapDirs = 6;
constexpr double kMinGapArcPx = 12;
constexpr double kMaxOtherGapShare = 0.25;
constexpr int kGapRunRatio = 3;  // the gap at least this many times the longest empty run elsewhere
constexpr int kGapJunctionDirs = 3;

// The longest circular run of flagged directions.
template <std::size_t N>
int longest_run(const std::array<std::uint8_t, N>& f) {
  int best = 0, cur = 0;
  for (std::size_t i = 0; i < 2 * N; ++i) {
    cur = f[i % N] ? cur + 1 : 0;
    best = std::max(best, cur);
  }
  return std::min(best, static_cast<int>(N));
}

// Runs shorter than this (directions) are a few outliers, not an occluder:
// one direction of margin. reach_in 0: one direction for every run (the look
// test, which the occluder's own interior moves little).
constexpr int kMinOccludedRun = 3;

// The directions a partial rim's profile must leave out: each run of `raw`
// (directions with no inlier or with an excluded edge point) and a margin
// either side. A straight occluder hiding an arc of half-angle alpha crosses
// the rim at alpha to its tangent: the pixels reach_in deep in the free
// directions within reach_in / (rho tan alpha) of the junction are the
// occluder's (a Lambert sphere 15 % hidden at rho 218: 8 sigma off with one
// direction of margin, 5 degrees, where 12 degrees were the occluder's).
// At least one direction; alpha taken as at least 10 degrees.
template <std::size_t N>
void hide_with_margin(const std::array<std::uint8_t, N>& raw, double reach_in, double rho,
                      std::array<std::uint8_t, N>& hidden) {
  constexpr int n = static_cast<int>(N);
  const double step = 2 * std::numbers::pi / n;
  int first = -1;  // a direction not in a run: the circular scan starts after it
  for (int k = 0; k < n; ++k)
    if (!raw[static_cast<std::size_t>(k)]) {
      first = k;
      break;
    }
  if (first < 0) {
    hidden.fill(1);
    return;
  }
  for (int i = 1; i <= n; ++i) {
    const int k = (first + i) % n;
    if (!raw[static_cast<std::size_t>(k)] || raw[static_cast<std::size_t>((k - 1 + n) % n)]) continue;
    int len = 0;  // a run starts at k
    while (len < n && raw[static_cast<std::size_t>((k + len) % n)]) ++len;
    const double alpha = std::max(0.5 * len * step, 10.0 * std::numbers::pi / 180);
    const int margin =
        len < kMinOccludedRun || reach_in <= 0
            ? 1
            : std::clamp(static_cast<int>(std::ceil((reach_in + 1.0) / (std::max(rho, 1.0) * std::tan(alpha)) / step)),
                         1, n / 8);
    for (int j = -margin; j < len + margin; ++j) hidden[static_cast<std::size_t>(((k + j) % n + n) % n)] = 1;
  }
}

void refine_profile(const cv::Mat& src, cv::Point origin, const Blob& blob, const UndistortTable& table,
                    const PipelineParams& params, BlobScratch& s, BlobFit& out) {
  const double rho = 0.5 * (out.fit.ellipse.a + out.fit.ellipse.b);
  const auto [reach_in, reach_out] = profile_reach(blob, rho, params);
  // Clipped at 255 (or 0), inside or behind the sphere: the profile's
  // unclipped part gives the size (apply_step_shift), the Zernike edge,
  // which sees the clipped step, does not.
  bool saturated = out.clipped;
  bool decide = blob.shade_weight < 0 || saturated || out.small_disc;
  out.profile = fit_silhouette_profile(src, origin, blob.roi, out.fit.ellipse, table, reach_in, reach_out, s.profile,
                                       decide, saturated);
  if (!saturated && out.profile.white_bins > 0) {
    // Clipped inside the limb, where the band does not reach: censored as
    // any clipped sphere (its look decided again on the censored profile).
    out.clipped = saturated = decide = true;
    out.profile = fit_silhouette_profile(src, origin, blob.roi, out.fit.ellipse, table, reach_in, reach_out, s.profile,
                                         decide, saturated);
  }
  const double weight = decide ? out.profile.weight : blob.shade_weight;
  out.shade_weight = weight;
  // A clipped edge whose unclipped part could not be fitted (too few bins
  // left once the clipped ones are censored: a wide blur) has no size.
  out.clipped_unfitted = saturated && !out.profile.step_ok;
  // Censored, the profile keeps only the rim's first few px of a shaded
  // sphere's limb (a Lambert limb at 57 % of a sphere clipped at 320 reaches
  // 255 some 11 px inside an 80 px rim): with a wide blur the limb and the
  // plain step then explain it about equally (limb_z 7-12 at blur 2.8-3.4 px),
  // their sizes 0.4-1 px apart, and the blend of the two was 5-40 sigma off.
  // A flat clipped sphere reads limb_z under 5; a clearly shaded one (weight
  // 1) is measured as such (blur 2.2 px: |error|/sigma RMS 1.3).
  out.clipped_look_unclear = saturated && out.profile.ok && weight < 1 && out.profile.limb_z > kClippedLimbZFlat;
  if (saturated && out.profile.step_ok)
    out.clipped_level = std::max(out.profile.step_level_in, out.profile.step_level_out) >= kSaturatedLevel
                            ? std::max(out.profile.step_level_in, out.profile.step_level_out)
                            : 255 - std::min(out.profile.step_level_in, out.profile.step_level_out);
  // A small disc's size from its profile; where that cannot be formed, the
  // paths below (the Zernike size; Pipeline::measure_blob rejects it below the
  // window rule).
  if (out.small_disc && [&] {
        // The whole size from the profile: the limb model's growth with the
        // look's weight, the plain step's with the rest (each the fit's own, from
        // the same Zernike ellipse); the variance blended likewise (an upper bound
        // of the blend's, the two fits share their pixels).
        // The plain step is fitted again over the edge's own reach only (3 edge
        // sigmas and 2 px inside): what lies deeper, a highlight, is not the
        // step's (a highlight on 20-25 px spheres: |error|/sigma RMS 1.61 with
        // the wide reach, 0.98 with this one).
        const ProfileFit& f = out.profile;
        if (weight > 0 && !(f.ok && f.grow_sd_px > 0)) return false;
        const double w = std::clamp(weight, 0.0, 1.0);
        ProfileFit near = f;
        if (w < 1) {
          near = near_step_fit(src, origin, blob, out.fit.ellipse, table, reach_in, reach_out,
                               out.edges.edge_width_px / std::sqrt(3.0), saturated, s);
          if (!near.step_ok || !(near.step_grow_sd_px > 0)) return false;
        }
        const double grow = w * f.limb_growth_px(rho) + (1 - w) * near.step_shift_px;
        out.fit.ellipse.a += grow;
        out.fit.ellipse.b += grow;
        out.fit.conic = conic_from_ellipse(out.fit.ellipse);
        out.size_sd_px =
            std::sqrt(w * f.grow_sd_px * f.grow_sd_px + (1 - w) * near.step_grow_sd_px * near.step_grow_sd_px);
        return true;
      }())
    return;
  if (saturated && !(weight > 0)) {
    out.fit.ellipse = apply_step_shift(out.fit.ellipse, out.profile);
    out.fit.conic = conic_from_ellipse(out.fit.ellipse);
    return;
  }
  if (!(weight > 0)) return;
  out.fit.ellipse = apply_profile_shift(out.fit.ellipse, out.profile, weight);
  out.fit.conic = conic_from_ellipse(out.fit.ellipse);
}

// The edge points' positions into s.dist_pts (raw frame) and s.undist_pts.
void undistort_edge_points(const CameraModel& camera, BlobScratch& s) {
  s.dist_pts.resize(s.edge_pts.size());
  for (std::size_t i = 0; i < s.edge_pts.size(); ++i) s.dist_pts[i] = {s.edge_pts[i].x, s.edge_pts[i].y};
  camera.undistort_pixels(s.dist_pts, s.undist_pts);
}

// The free arc of a partially occluded sphere measured again on its own
// candidates. The detector takes each point's curvature from its neighbours
// over ~24 px (3 x 3 cells of 8 px) and the edge width from the whole call;
// with the occluder's chord in the call, the curvature near the junctions mixes
// rim and chord, and the free arc's ends - where a partial arc's size and
// centre are decided - came out inward (0.011 px over their first 2 px, 0.003
// px at 6-8 px; without the curvature correction there is no such dip), the
// range on average +0.58 of its sigma too far at 39 % hidden, +0.43 at 30 %
// (docs/accuracy.md, "The free arc measured on its own").
// Candidates outside the free arc's angular span (about the fitted centre,
// undistorted) are left out, and the arc is fitted again. The band itself is
// kept (tracking and the page use it). Keeps the first fit when the second
// cannot stand on its own.
void remeasure_free_arc(const cv::Mat& gray, const Blob& blob, bool cleaned, const CameraModel& camera,
                        const UndistortTable& table, const zernike::EdgeDetector& edges, const PipelineParams& params,
                        const FitParams& fit_params, BlobScratch& s, BlobFit& out) {
  const Ellipse& e = out.fit.ellipse;
  std::vector<double> ang;
  ang.reserve(s.undist_pts.size());
  for (std::size_t i = 0; i < s.undist_pts.size() && i < out.fit.inlier_mask.size(); ++i)
    if (out.fit.inlier_mask[i]) ang.push_back(std::atan2(s.undist_pts[i].y - e.cy, s.undist_pts[i].x - e.cx));
  if (static_cast<int>(ang.size()) < params.fit.min_points) return;
  std::sort(ang.begin(), ang.end());
  const auto [end, gap] = largest_gap(ang.size(), [&](std::size_t i) { return ang[i]; });
  const double gap_end = ang[end], span = 2 * std::numbers::pi - gap;
  std::vector<cv::Point> full;
  full.swap(s.band);
  s.band.reserve(full.size());
  for (const cv::Point& p : full) {
    const cv::Point2d q = table(p.x, p.y);
    const double a = std::remainder(std::atan2(q.y - e.cy, q.x - e.cx) - gap_end, 2 * std::numbers::pi);
    if ((a < 0 ? a + 2 * std::numbers::pi : a) <= span) s.band.push_back(p);
  }
  Blob arc_blob = blob;  // this frame's width as the start: the chord's edge has the rim's blur
  if (out.edges.width_estimated) {
    arc_blob.width_var_r = out.edges.width_var_r;
    arc_blob.width_var_q = out.edges.width_var_q;
  }
  std::vector<zernike::EdgePoint> first_pts;
  first_pts.swap(s.edge_pts);
  const zernike::EdgeStats st = detect_edges(gray, arc_blob, cleaned, edges, params, s);
  s.band.swap(full);
  EllipseFit refit;
  if (static_cast<int>(s.edge_pts.size()) >= params.fit.min_points) {
    undistort_edge_points(camera, s);
    FitParams fp = fit_params;
    if (st.window_px > 0) fp.edge_window_px = st.window_px;
    refit = fit_ellipse_robust(s.undist_pts, fp, s.fit);
  }
  if (refit.ok) {
    out.fit = std::move(refit);
    out.edges = st;
    return;
  }
  // Back to the first measurement of the free arc.
  s.edge_pts.swap(first_pts);
  undistort_edge_points(camera, s);
}

// A shaded sphere's size is the profile fit's (apply_profile_shift grows the
// Zernike ellipse by weight x the profile's growth, which is measured from that
// ellipse: the Zernike size error enters (1 - weight)-fold, the profile's
// weight-fold); its centre stays the Zernike fit's. The covariance of the
// ellipse parameters becomes M C M^T + weight^2 sd^2 g g^T, with g the
// parameters' change per px of uniform growth and M = I - weight g a^T, a the
// gradient of the mean radius (a . g = 1). Before, the size's sigma was the
// Zernike fit's, whose residuals the limb ramp inflates: |error|/sigma RMS
// 0.56-0.64 at a 60 % limb.
std::array<double, 25> shaded_size_cov(const Ellipse& e, const std::array<double, 25>& cov, double weight,
                                       double grow_sd_px) {
  const EllipseParams p0 = ellipse_params(e);
  constexpr double h = 1e-3;
  Ellipse grown = e;
  grown.a += h;
  grown.b += h;
  const EllipseParams pg = ellipse_params(grown);
  Eigen::Matrix<double, 5, 1> g, a;
  for (int k = 0; k < 5; ++k) {
    g(k) = (pg[static_cast<std::size_t>(k)] - p0[static_cast<std::size_t>(k)]) / h;
    EllipseParams pk = p0;
    const double step = 1e-6 * std::max(1.0, std::abs(p0[static_cast<std::size_t>(k)]));
    pk[static_cast<std::size_t>(k)] += step;
    const auto ek = ellipse_from_params(pk);
    if (!ek) return cov;
    a(k) = (0.5 * (ek->a + ek->b) - 0.5 * (e.a + e.b)) / step;
  }
  if (!(std::abs(a.dot(g) - 1) < 0.05)) return cov;  // not the mode it should be: leave the covariance alone
  const double w = std::clamp(weight, 0.0, 1.0);
  const Eigen::Matrix<double, 5, 5> M = Eigen::Matrix<double, 5, 5>::Identity() - w * g * a.transpose();
  const Eigen::Map<const Eigen::Matrix<double, 5, 5, Eigen::RowMajor>> C(cov.data());
  const Eigen::Matrix<double, 5, 5> Cn = M * C * M.transpose() + (w * w * grow_sd_px * grow_sd_px) * g * g.transpose();
  std::array<double, 25> out{};
  Eigen::Map<Eigen::Matrix<double, 5, 5, Eigen::RowMajor>>(out.data()) = Cn;
  return out;
}

}  // namespace

BlobFit fit_blob(const cv::Mat& gray, const Blob& blob, const CameraModel& camera, const UndistortTable& table,
                 const zernike::EdgeDetector& edges, const PipelineParams& params, BlobScratch& s, bool widened) {
  BlobFit out;
  // A partial rim's hidden directions (as profile_refine's skip_dirs): for
  // the look test, and with the margin the growth's deeper pixels need.
  std::array<std::uint8_t, kDirs> hidden{}, hidden_deep{};
  double partial_weight = 0;      // a shaded partial rim's look weight
  bool interior_clipped = false;  // a partial rim clipped inside its limb: its profiles censored
  double unclear_size_sd = 0;     // such a rim whose look is in doubt: sized flat, with this size sigma (px)
  build_band(gray, blob, params, s);
  const bool cleaned = params.impulse_filter && may_hold_impulses(gray(blob.roi));
  if (cleaned) clean_impulses(gray(blob.roi), params.impulse_threshold, s);
  out.edges = detect_edges(gray, blob, cleaned, edges, params, s);
  if (static_cast<int>(s.edge_pts.size()) < params.fit.min_points) {
    out.reason = "too few edge points (" + std::to_string(s.edge_pts.size()) + " < fit.min_points " +
                 std::to_string(params.fit.min_points) + ")";
    return out;
  }
  undistort_edge_points(camera, s);
  FitParams fit_params = params.fit;
  if (out.edges.window_px > 0) fit_params.edge_window_px = out.edges.window_px;
  out.fit = fit_ellipse_robust(s.undist_pts, fit_params, s.fit);
  if (!out.fit.ok) {
    out.reason = "ellipse fit failed: " + out.fit.reason;
    return out;
  }
  // Partial occlusion: measure from the free arc (measure/arc_select.hpp).
  out.arc = select_free_arc(s.undist_pts, out.fit, fit_params, s.fit, out.edges.edge_width_px, s.arc_pts);
  if (!out.fit.ok) {
    out.reason = "ellipse fit failed: " + out.fit.reason;
    return out;
  }
  // A rim with a gap the free-arc selection did not take for an occlusion
  // (no edge points there at all: a dark object before a dark background
  // hiding 15 % of a Lambert sphere's rim, its chord's points lost in the
  // edge checks) is a partial rim all the same: measured as one (its size from
  // the free arc's profile, its centre from the tangent rays), not as a whole
  // rim whose profile pools the object (9-12 sigma off, valid).
  if (!out.arc.occluded && !blob.from_edges) {  // an edge-search rim has its own share (Blob::rim_fraction)
    const std::array<std::uint8_t, kDirs> gaps = rim_gap_dirs(s, out.fit, true);
    const int run = longest_run(gaps);
    const double rho = 0.5 * (out.fit.ellipse.a + out.fit.ellipse.b);
    // Empty directions elsewhere (beyond kGapJunctionDirs of the gap's ends,
    // where the junctions' excluded points lie).
    int run_start = -1;
    for (int k = 0; k < kDirs && run_start < 0; ++k) {
      int len = 0;
      while (len < kDirs && gaps[static_cast<std::size_t>((k + len) % kDirs)]) ++len;
      if (len == run && !gaps[static_cast<std::size_t>((k + kDirs - 1) % kDirs)]) run_start = k;
    }
    int others = 0, other_run = 0, cur = 0;  // empty directions elsewhere, and their longest run
    for (int j = run + kGapJunctionDirs; j < kDirs - kGapJunctionDirs; ++j) {
      const bool g = gaps[static_cast<std::size_t>((run_start + j) % kDirs)];
      others += g;
      cur = g ? cur + 1 : 0;
      other_run = std::max(other_run, cur);
    }
    // One gap in an otherwise covered rim: under defocus the edge checks thin
    // the points all round, and a run of empty directions there is no gap;
    // on a large image (5 degrees are 20 px at rho 230) single empty
    // directions between sparse points are common.
    if (run >= kMinGapDirs && run * 2 * std::numbers::pi / kDirs * rho >= kMinGapArcPx && run_start >= 0 &&
        others <= kMaxOtherGapShare * (kDirs - run) && run >= kGapRunRatio * other_run) {
      out.rim_gap = true;
      out.arc.free_fraction = std::min(out.arc.free_fraction, 1.0 - static_cast<double>(run) / kDirs);
    }
  }
  if (out.edges.window_px > 0)
    out.small_disc = 0.5 * (out.fit.ellipse.a + out.fit.ellipse.b) < small_disc_radius_px(out.edges);
  // A tracked flat sphere skips the profile; the last one's width stands in
  // for it (Blob::profile_var). Where this frame's width estimate failed
  // against it (blur 3.9 px, noise 5: collapsed on most tracked frames, 2-4 mm
  // off at 7-13 sigma, valid) the blob is measured again from that width as a
  // new one, its look and profile fitted afresh (the size's sigma below needs
  // the profile's step).
  if (!widened && params.profile_refine && blob.shade_weight == 0 && blob.profile_var > 0 && out.edges.window_px > 0 &&
      out.fit.structure_rms_px <= params.max_fit_rms_px && needs_wider_level(out.edges, blob.profile_var, edges)) {
    Blob again = widened_blob(blob, blob.profile_var);
    again.shaded = -1;
    again.shade_weight = -1;
    return fit_blob(gray, again, camera, table, edges, params, s, true);
  }
  if (params.profile_refine) {
    const cv::Mat& src = cleaned ? s.roi_clean : gray;
    const cv::Point origin = cleaned ? blob.roi.tl() : cv::Point(0, 0);
    out.clipped = edge_clipped(gray, cv::Point(0, 0), blob, s);  // the raw frame: the impulse filter evens out 255s
    // An edge-search rim with an arc missing is as good as occluded here:
    // the profile pooled over the whole rim takes in what hides the arc (a
    // Lambert sphere 21 % hidden whose edge search found 74 % of the rim and
    // no occlusion: read flat, limb_z 7 against 130 unhidden, 0.35 mm off at
    // 8-11 sigma, valid).
    if (out.arc.occluded || out.rim_gap || (blob.from_edges && blob.rim_fraction < kPartialRimShare)) {
      // The profile stage pools the whole rim, the occluder's edge with it.
      // The look is decided on the free arc only: directions (about the
      // centre) that hold an excluded edge point or no inlier, and their
      // neighbours, are left out, so the occluder's own edge cannot read as
      // a limb. A shaded sphere sized by the Zernike step model alone is a
      // few tenths of a pixel small: its free arc's wide profile fit gives
      // the growth (below, once the free arc is measured).
      if (blob.shade_weight != 0) {
        const Ellipse& e = out.fit.ellipse;
        const auto dir = [&](cv::Point2d q) {
          const double t = std::atan2(q.y - e.cy, q.x - e.cx);
          return std::clamp(static_cast<int>((t + std::numbers::pi) / (2 * std::numbers::pi) * kDirs), 0, kDirs - 1);
        };
        // Hidden: directions with an excluded edge point, or with no inlier
        // at all (the occluder's chord may hold no candidate the fit kept or
        // excluded: a Lambert sphere 21 % hidden read flat over a mask of
        // outliers only, limb_z 7 against 130 on the whole rim, 0.35 mm off
        // at 8-11 sigma), and their neighbours.
        const std::array<std::uint8_t, kDirs> raw = rim_gap_dirs(s, out.fit);
        const auto [reach_in, reach_out] = profile_reach(blob, 0.5 * (e.a + e.b), params);
        hide_with_margin(raw, 0.0, 0.5 * (e.a + e.b), hidden);
        hide_with_margin(raw, reach_in, 0.5 * (e.a + e.b), hidden_deep);
        std::vector<cv::Point> free_band;
        for (const cv::Point& p : s.band_full.empty() ? s.band : s.band_full)
          if (!hidden[static_cast<std::size_t>(dir(table(p.x, p.y)))]) free_band.push_back(p);
        // The band alone misses a limb under blur and noise (Lambert, limb
        // at 37 %, blur 1.8 px, noise 5.5, 14 % hidden: read flat, 0.3 mm
        // off at 8 sigma); the wide fit's look test on the free directions
        // (as refine_profile's for a whole rim) sees it. Either reading a
        // limb makes the sphere shaded; its weight is the wide test's (or the
        // look carried while tracking).
        ProfileFit wide = fit_silhouette_profile(src, origin, blob.roi, e, table, reach_in, reach_out, s.profile, true,
                                                 false, hidden);
        if (wide.white_bins > 0) {
          // Clipped inside the limb (the rim is not: out.clipped): censored,
          // as refine_profile does for a whole rim, and as there a censored
          // look in doubt has no size.
          interior_clipped = true;
          wide = fit_silhouette_profile(src, origin, blob.roi, e, table, reach_in, reach_out, s.profile, true, true,
                                        hidden);
          if (wide.ok && wide.weight < 1 && wide.limb_z > kClippedLimbZFlat) {
            if (!wide.step_ok) {
              out.reason =
                  "saturated inside the limb of a partial rim: its censored profile does not tell a shaded "
                  "limb from a flat step";
              return out;
            }
            // Sized as flat (the Zernike edge), with a sigma that covers the
            // limb model's answer: half the two growths' difference (a real
            // ball lit from above, clipped on its top: 0.7-1 px at rho 230).
            unclear_size_sd = 0.5 * std::abs(wide.limb_growth_px(0.5 * (e.a + e.b)) - wide.step_shift_px);
            wide.weight = 0;
          }
        }
        // The edge width checked as for a whole rim (below): a defocused
        // rim whose width estimate collapsed scatters its points into gaps.
        // Measured again there; should it fail again, a partial rim has no
        // size to fall back on.
        if (double var = 0; !interior_clipped && wider_level(out, wide, wide.weight, edges, params, var)) {
          if (!widened) return fit_blob(gray, widened_blob(blob, var), camera, table, edges, params, s, true);
          out.reason =
              "partial rim of a defocused sphere: the edge width could not be estimated at the window its "
              "profile's blur asks for";
          return out;
        }
        const double wide_weight = wide.weight;
        const bool band_limb = fit_silhouette_profile(src, origin, free_band, e, table, s.profile).weight > 0;
        partial_weight = blob.shade_weight > 0 ? blob.shade_weight : wide_weight;
        if (band_limb && !(partial_weight > 0)) {
          out.reason =
              "partially occluded sphere of unclear look: its free arc's band reads a limb, its wide profile does not";
          return out;
        }
      }
      // A clipped step moves the Zernike edge toward the dark side; only the
      // whole rim's censored profile can size it (refine_profile).
      if (out.clipped) {
        out.reason = "partially occluded saturated sphere: the clipped edge's size needs the whole rim's profile";
        return out;
      }
      // Flat on its free arc (the look is decided again once the rim is
      // whole), or shaded with the weight found here.
      out.shade_weight = partial_weight > 0 ? partial_weight : blob.shade_weight;
    } else if (out.small_disc || blob.shade_weight != 0 || out.clipped) {
      refine_profile(src, origin, blob, table, params, s, out);
      // The wide profile measures the blur from every pixel of the rim; the
      // edge operator's own width estimate rests on its window's moments and
      // can fail outright when the blur outgrows the 7x7 pair under noise
      // (blur 3.9 px, contrast 131, noise 5: read as 0, the 7x7 edge 1 px
      // outside the silhouette, 8 sigma off, only fit.max_rms_px rejecting
      // it). Where the profile's blur asks for a wider level than the one
      // used, the edges are measured again from that width. Should the
      // estimate fall short there again (noise 9: it does), the centre is the
      // edge points' and the size the plain step's (below).
      if (double var = 0;
          !out.small_disc && !out.clipped && wider_level(out, out.profile, out.shade_weight, edges, params, var)) {
        if (!widened) return fit_blob(gray, widened_blob(blob, var), camera, table, edges, params, s, true);
        if (!(out.shade_weight > 0)) {
          // Sized by the plain step, as a small disc is: fitted again over
          // the edge's own reach (3 blur sigmas and 2 px inside), what lies
          // deeper (a highlight) not being the step's, its sigma covering the
          // wide fit's answer too (a highlight and a dust speck at rho 45:
          // 7 sigma with the wide fit's size and sigma alone). Not when the
          // profile reads a limb it did not take (Lambert 24 %, limb_z 39,
          // weight 0: 31 sigma as a step), nor when the step lies beyond the
          // fit's 1.5 px (the edge points further off than it can say).
          const auto [reach_in, reach_out] = profile_reach(blob, 0.5 * (out.fit.ellipse.a + out.fit.ellipse.b), params);
          const ProfileFit near = out.profile.limb_z > kClippedLimbZFlat || !out.profile.step_ok
                                      ? ProfileFit{}
                                      : near_step_fit(src, origin, blob, out.fit.ellipse, table, reach_in, reach_out,
                                                      out.profile.step_sigma_px, false, s);
          if (!near.step_ok || !(near.step_grow_sd_px > 0)) {
            out.reason =
                "defocused edge: its width could not be estimated at the window its profile's blur asks for, and the "
                "profile's plain step could not size it (a limb, or a step beyond the fit)";
            return out;
          }
          const double d = near.step_shift_px - out.profile.step_shift_px;
          out.fit.ellipse = apply_step_shift(out.fit.ellipse, near);
          out.fit.conic = conic_from_ellipse(out.fit.ellipse);
          out.size_sd_px = std::sqrt(near.step_grow_sd_px * near.step_grow_sd_px + d * d);
        }
      } else if (widened && !out.small_disc && !out.clipped && !(out.shade_weight > 0) && out.profile.step_ok) {
        // Measured again at the wider window, its width estimate rests on
        // few points (40-80 under noise 5-6, against 500 at noise 3) and
        // falls short of the profile's by up to 4x: the size then 0.1-0.2 px
        // small. The size's sigma covers the plain step's answer (as a clipped
        // rim's unclear look: half the two models' difference is not enough
        // here, the step being the better-founded of the two).
        const double fit_var = out.fit.noise_px * out.fit.noise_px * out.fit.corr_points / std::max(1, out.fit.inliers);
        out.size_sd_px = std::sqrt(fit_var + out.profile.step_shift_px * out.profile.step_shift_px +
                                   out.profile.step_grow_sd_px * out.profile.step_grow_sd_px);
      }
    } else {
      out.shade_weight = 0;
    }
    out.shaded = out.shade_weight >= 0.5 ? 1 : 0;
  }
  if (out.arc.occluded) remeasure_free_arc(gray, blob, cleaned, camera, table, edges, params, fit_params, s, out);
  if (unclear_size_sd > 0 && !(partial_weight > 0)) {
    out.arc_grow_px = 0;
    out.arc_grow_sd_px = unclear_size_sd;
    out.fit.param_cov = shaded_size_cov(out.fit.ellipse, out.fit.param_cov, 1.0, unclear_size_sd);
  }
  if (partial_weight > 0) {
    // A shaded partial rim: the growth from its free arc's wide profile on
    // the final ellipse, as refine_profile's for a whole rim; the edge points
    // the tangent rays take grow with it (solve_blob) and the size's sigma is
    // the profile's (blob_sigma).
    const cv::Mat& src = cleaned ? s.roi_clean : gray;
    const cv::Point origin = cleaned ? blob.roi.tl() : cv::Point(0, 0);
    const Ellipse e = out.fit.ellipse;
    const double rho = 0.5 * (e.a + e.b);
    const auto [reach_in, reach_out] = profile_reach(blob, rho, params);
    const ProfileFit f = fit_silhouette_profile(src, origin, blob.roi, e, table, reach_in, reach_out, s.profile, false,
                                                interior_clipped, hidden_deep);
    if (!f.ok || !(f.grow_sd_px > 0)) {
      out.reason = "partial rim of a shaded sphere: the limb profile of its free arc could not be fitted";
      return out;
    }
    const double w = std::clamp(partial_weight, 0.0, 1.0);
    out.profile = f;
    out.arc_grow_px = w * f.limb_growth_px(rho);
    out.arc_grow_sd_px = w * f.grow_sd_px;
    out.fit.param_cov = shaded_size_cov(e, out.fit.param_cov, w, f.grow_sd_px);
    out.fit.ellipse = apply_profile_shift(e, f, w);
    out.fit.conic = conic_from_ellipse(out.fit.ellipse);
  }
  out.ok = true;
  return out;
}

std::string Pipeline::frame_error(const Frame& frame) const {
  if (frame.meta.status != FrameStatus::ok)
    return frame.meta.error.empty() ? std::string("frame ") + to_string(frame.meta.status) : frame.meta.error;
  const cv::Mat& img = frame.image;
  if (img.empty() || img.type() != CV_8UC1) return "frame is empty or not 8-bit mono";
  // The cold search decimates by segmentation.decimation (cv::resize throws
  // below one decimated pixel); a frame this small holds no measurable sphere.
  const int min_side = std::max(16, 4 * std::max(1, params_.segment.decimation));
  if (img.cols < min_side || img.rows < min_side)
    return "frame " + size_text(img.size()) + " too small: both sides must be at least " + std::to_string(min_side) +
           " px (16, and 4 x segmentation.decimation " + std::to_string(params_.segment.decimation) + ")";
  if (camera_.image_size && img.size() != *camera_.image_size)
    return "wrong frame size " + size_text(img.size()) + ", calibration is for " + size_text(*camera_.image_size);
  return {};
}

// A cold search's blobs keep the edge width of the sphere they were already
// tracking as the estimate's start. The look (shaded or not) is decided again
// there, so a change of lighting is followed within redetect_every frames.
void Pipeline::carry_widths(std::vector<Blob>& found) const {
  for (Blob& b : found)
    for (const Blob& old : prior_)
      if (cv::norm(b.center_px - old.center_px) < 0.25 * old.radius_px &&
          std::abs(b.radius_px - old.radius_px) < 0.2 * old.radius_px + 4) {
        b.width_var_r = old.width_var_r;
        b.width_var_q = old.width_var_q;
        break;
      }
}

// Tracked blobs from the previous frame's regions, else (and periodically) the
// full search: the fast path (Otsu on the decimated frame) or the edge search,
// whichever found the spheres last (segmentation.edge_search).
Pipeline::FoundBlobs Pipeline::find_blobs(const cv::Mat& img) {
  FoundBlobs f;
  const bool redetect =
      params_.redetect_every > 0 && frames_since_cold_ + 1 >= static_cast<std::uint64_t>(params_.redetect_every);
  if (params_.tracking && !prior_.empty() && !redetect)
    f.blobs = segment_tracked(img, params_.segment, prior_, scratch_.segment);
  if (!f.blobs.empty()) {
    ++frames_since_cold_;
    f.used_edges = f.blobs.front().from_edges;
    return f;
  }
  f.cold = true;
  const EdgeSearch es = params_.segment.edge_search;
  f.used_edges = es == EdgeSearch::always || (es == EdgeSearch::automatic && edges_first_);
  f.blobs = f.used_edges ? segment_edges(img, params_.segment) : segment_frame(img, params_.segment);
  frames_since_cold_ = 0;
  carry_widths(f.blobs);
  return f;
}

namespace {

// What measure_blob's steps read: the pipeline's camera and parameters and its
// per-frame scratch (the fit's points; measure() is single-threaded).
struct BlobContext {
  const CameraModel& camera;
  const PipelineParams& params;
  BlobScratch& scratch;
};

// The fit residual's plausibility gate. Its noise part is no reason to
// reject a flat sphere: the covariance carries it. Its shape part is: a
// merged blob, a reflection, a bent edge. An edge whose points scatter by
// several pixels is no edge at all. A shaded sphere keeps the whole RMS
// gate: its size is the limb profile's, whose sigma the residuals do not
// enter, and a noisy shaded rim is one whose limb a highlight or a wide blur
// disturbs (5 of the 6 spheres valid beyond 5 sigma that the shape-part gate
// let through on unseen sweep seeds 6-10 were shaded, 5 with a highlight).
constexpr double kMaxNoiseRmsShare = 4.0;
bool fit_plausible(const BlobFit& bf, const PipelineParams& params) {
  const EllipseFit& fit = bf.fit;
  if (bf.shade_weight > 0) return fit.rms_px <= params.max_fit_rms_px;
  return fit.structure_rms_px <= params.max_fit_rms_px && fit.rms_px <= kMaxNoiseRmsShare * params.max_fit_rms_px;
}

// The fit's ellipse, residual and (when asked for) its inlier edge points:
// published for a rejected sphere too, so the page shows what was fitted.
void publish_fit(const EllipseFit& fit, const BlobScratch& scratch, bool collect_edges, SphereResult& r) {
  r.ellipse = fit.ellipse;
  r.conic = fit.conic;
  r.ellipse_center_px = r.center_px = {fit.ellipse.cx, fit.ellipse.cy};
  r.edge_points = fit.inliers;
  r.fit_rms_px = fit.rms_px;
  if (!collect_edges) return;
  r.edge_px.reserve(static_cast<std::size_t>(fit.inliers));
  for (std::size_t i = 0; i < scratch.dist_pts.size() && i < fit.inlier_mask.size(); ++i)
    if (fit.inlier_mask[i])
      r.edge_px.emplace_back(static_cast<float>(scratch.dist_pts[i].x), static_cast<float>(scratch.dist_pts[i].y));
}

// Points moved away from the ellipse's centre by `grow` px each (a uniform
// growth of the silhouette they lie on).
void grow_radially(std::vector<cv::Point2d>& pts, const Ellipse& e, double grow) {
  for (cv::Point2d& p : pts) {
    const cv::Point2d d = p - cv::Point2d(e.cx, e.cy);
    const double n = std::hypot(d.x, d.y);
    if (n > 0) p += d * (grow / n);
  }
}

// The sphere from the fit, and the tests that the answer is a sphere of the
// configured size where one can be: a shape a sphere there could have, inside
// sphere.expected_range_mm. Sets r's centre and position (also when rejected);
// returns why not, or empty. `from_arc`: solved from the rays of a partial rim.
std::string solve_blob(const BlobContext& cx, const Blob& blob, const BlobFit& bf, SphereSolution& sol,
                       CenterMethod& method, bool& from_arc, SphereResult& r) {
  const EllipseFit& fit = bf.fit;
  // The tangent-ray method uses the inlier edge points only. A partially
  // occluded sphere is solved from its free arc with the sphere model itself
  // (three parameters): on a partial arc the ellipse's two further shape
  // parameters are poorly held. So is an edge-search rim with any arc
  // missing (kPartialRimShare): where it meets a background of its own grey
  // the edge fades, and the ellipse fitted across a gap of 4-9 % of the rim
  // came out 1-3 sigma too large, every time (Clutter.PartialRimSwitch*).
  auto& inliers = cx.scratch.inlier_pts;
  inliers.clear();
  const bool partial = bf.arc.occluded || bf.rim_gap || (blob.from_edges && blob.rim_fraction < kPartialRimShare);
  // The limb of a shaded sphere pulls the edge points inward by tenths of a
  // pixel (Lambert at blur 2 px, an edge-search rim of 50-80 %: 0.8-1 mm off,
  // 12-36 sigma, when solved from them as they were): on a partial rim they
  // grow by the free arc's profile growth (fit_blob), as the ellipse did.
  // Without one (the profile stage off) a shaded partial rim cannot be sized.
  const bool grown = bf.arc_grow_sd_px > 0;
  if (partial && bf.shade_weight > 0 && !grown)
    return "partial rim of a shaded sphere: its size needs the profile of its free arc (" +
           std::to_string(static_cast<int>(std::lround(100 * blob.rim_fraction))) + " % of the rim found)";
  method = partial ? CenterMethod::tangent : cx.params.center_method;
  if (method == CenterMethod::tangent)
    for (std::size_t i = 0; i < cx.scratch.undist_pts.size(); ++i)
      if (fit.inlier_mask[i]) inliers.push_back(cx.scratch.undist_pts[i]);
  if (partial && grown) grow_radially(inliers, fit.ellipse, bf.arc_grow_px);
  sol = solve_sphere(method, fit.conic, inliers, cx.camera, cx.params.radius_mm);
  // No fallback to the cone for an occluded sphere: on a free arc the
  // ellipse's size and shape are held so poorly that the cone's answer lay
  // five of its sigmas off (0.35 mm for a 35 %-occluded sphere).
  if (!sol.ok && bf.arc.occluded) return "partially occluded: the sphere fit on the free arc failed: " + sol.reason;
  if (!sol.ok && partial) {  // the partial rim's ellipse and the cone, with their own sigma
    method = CenterMethod::cone;
    sol = solve_sphere(method, fit.conic, inliers, cx.camera, cx.params.radius_mm);
  }
  if (!sol.ok) return "sphere solution failed: " + sol.reason;
  from_arc = partial && method == CenterMethod::tangent;
  r.center_px = sol.center_px;
  r.position_mm = sol.position_mm;
  if (from_arc) {
    const double shape = arc_shape_error_px(inliers, sol.position_mm, cx.params.radius_mm, cx.camera);
    if (!(shape <= cx.params.max_shape_error_px))
      return "not sphere-shaped: the free arc lies " + std::to_string(shape) +
             " px RMS from the silhouette of a sphere at that position";
  } else {
    const double shape = shape_error_px(fit.ellipse, sol.position_mm, cx.params.radius_mm, cx.camera);
    if (!(shape <= cx.params.max_shape_error_px))
      return "not sphere-shaped: axes differ by " + std::to_string(shape) + " px from a sphere at that position";
  }
  if (cx.params.expected_zmax_mm > 0 &&
      (sol.position_mm[2] < cx.params.expected_zmin_mm || sol.position_mm[2] > cx.params.expected_zmax_mm))
    return "z " + std::to_string(sol.position_mm[2]) + " mm outside sphere.expected_range_mm";
  return {};
}

// Uncertainty: the fit's covariance through the sphere geometry
// (measure/uncertainty.hpp), grown where a partial rim's own checks say its
// errors are larger than its residuals show. Returns why there is none, or empty.
std::string blob_sigma(const BlobContext& cx, const BlobFit& bf, const SphereSolution& sol, CenterMethod method,
                       bool from_arc, SphereSigma& sg) {
  const EllipseFit& fit = bf.fit;
  const auto& inliers = cx.scratch.inlier_pts;
  const bool small_size = !from_arc && bf.size_sd_px > 0;  // a small disc's, or a step's the edges could not size
  const bool shaded_size = !from_arc && bf.shade_weight > 0 && bf.profile.ok && bf.profile.grow_sd_px > 0;
  sg = from_arc ? tangent_sphere_sigma(inliers, cx.camera, cx.params.radius_mm, sol.position_mm, fit.corr_points)
                : propagate_sphere_sigma(fit.ellipse,
                                         small_size    ? shaded_size_cov(fit.ellipse, fit.param_cov, 1.0, bf.size_sd_px)
                                         : shaded_size ? shaded_size_cov(fit.ellipse, fit.param_cov, bf.shade_weight,
                                                                         bf.profile.grow_sd_px)
                                                       : fit.param_cov,
                                         method, cx.camera, cx.params.radius_mm);
  if (!sg.ok) return "no uncertainty: the fit's covariance is degenerate";
  if (from_arc && bf.arc_grow_sd_px > 0) {
    // The growth's own sigma through the tangent rays: the solution's change
    // per px of growth, by a forward difference.
    constexpr double h = 0.01;
    auto& moved = cx.scratch.grown_pts;
    moved.assign(inliers.begin(), inliers.end());
    grow_radially(moved, fit.ellipse, h);
    const SphereSolution sh = solve_sphere(CenterMethod::tangent, fit.conic, moved, cx.camera, cx.params.radius_mm);
    if (!sh.ok) return "no uncertainty: the tangent rays of the grown free arc have no solution";
    const cv::Vec3d dp = (sh.position_mm - sol.position_mm) / h;
    const cv::Point2d dc = (sh.center_px - sol.center_px) / h;
    const double v = bf.arc_grow_sd_px * bf.arc_grow_sd_px;
    sg.cov_mm += v * (dp * dp.t());
    for (int k = 0; k < 3; ++k) sg.sigma_mm[k] = std::sqrt(sg.cov_mm(k, k));
    sg.sigma_3d_mm = std::sqrt(cv::trace(sg.cov_mm));
    sg.sigma_px = {std::sqrt(sg.sigma_px.x * sg.sigma_px.x + v * dc.x * dc.x),
                   std::sqrt(sg.sigma_px.y * sg.sigma_px.y + v * dc.y * dc.y)};
  }
  if (from_arc) {
    const double birge = split_arc_ratio(inliers, cx.camera, cx.params.radius_mm, sol.position_mm, fit.corr_points);
    if (birge > 1) {
      const double k = std::sqrt(birge);
      sg.sigma_px *= k;
      sg.sigma_mm *= k;
      sg.sigma_3d_mm *= k;
      sg.cov_mm *= birge;
    }
  }
  if (bf.arc.occluded) {
    // The free arc's two models must agree within their sigmas, or the sigma
    // grows to cover their difference (measure/uncertainty.hpp); a gross
    // disagreement then fails sphere.max_sigma_mm. No hard chi2 gate: a real
    // ball is not quite round, and one rejected frames of
    // tests/app/test_real_frames.cpp whose free-arc answer is good.
    const SphereSolution cone = solve_sphere(CenterMethod::cone, fit.conic, inliers, cx.camera, cx.params.radius_mm);
    const ModelAgreement agree =
        cone.ok ? check_model_agreement(sol.position_mm, sg, cone.position_mm,
                                        propagate_sphere_sigma(fit.ellipse, fit.param_cov, CenterMethod::cone,
                                                               cx.camera, cx.params.radius_mm),
                                        cx.camera)
                : ModelAgreement{};
    if (!agree.ok) return "partially occluded: no ellipse fit of the free arc to check the sphere fit against";
    sg = agree.widened;
  }
  // A sphere found by the edge search on part of its rim (clutter: the rest
  // has no contrast) is solved from the tangent rays too, but its covariance
  // covers both that and the ellipse fit's own, propagated, in every
  // direction: on a textured background neither alone covered the errors
  // (tests/eval, Clutter.*), and the larger of the two by trace kept the
  // other's thin direction (7.4 sigma on one axis).
  if (from_arc && !bf.arc.occluded) {
    const SphereSigma se =
        propagate_sphere_sigma(fit.ellipse, fit.param_cov, cx.params.center_method, cx.camera, cx.params.radius_mm);
    if (se.ok) sg = cover_sigma(sg, se, sol.position_mm, cx.camera);
  }
  return {};
}

// The region, look and edge width a valid sphere hands to the next frame's
// tracked search. Track from the distorted edge points' extent: exact even
// near the corners.
void track_blob(const BlobContext& cx, Blob&& blob, const BlobFit& bf, std::vector<Blob>& tracked) {
  Blob next = std::move(blob);
  next.contour = {};  // the next frame traces its own
  next.shaded = bf.shaded;
  next.shade_weight = bf.shade_weight;
  next.width_var_r = bf.edges.width_estimated ? bf.edges.width_var_r : -1;
  next.width_var_q = bf.edges.width_estimated ? bf.edges.width_var_q : -1;
  if (bf.profile.step_ok) next.profile_var = profile_blur_var(bf.profile, bf.shade_weight);
  if (!next.from_edges) {  // an edge blob keeps its rim ellipse: its band may cover only part of the rim
    const cv::Rect ext = cv::boundingRect(cx.scratch.band);
    next.center_px = {ext.x + 0.5 * (ext.width - 1), ext.y + 0.5 * (ext.height - 1)};
    next.radius_px = 0.5 * std::max(ext.width, ext.height) - cx.params.band_half_width_px;
  }
  tracked.push_back(std::move(next));
}

}  // namespace

bool Pipeline::measure_blob(const cv::Mat& img, Blob& blob, Measurement& m, std::vector<Blob>& tracked) {
  SphereResult r;
  r.roi = blob.roi;
  r.ellipse = {blob.center_px.x, blob.center_px.y, blob.radius_px, blob.radius_px, 0};
  r.ellipse_center_px = r.center_px = blob.center_px;
  const auto reject = [&](std::string why) {
    r.valid = false;
    r.reason = std::move(why);
    m.spheres.push_back(r);
    return false;
  };
  if (blob.touches_border) return reject("cut by the image border");
  if (!blob.reason.empty()) return reject(blob.reason);
  if (table_.empty() || table_size_ != img.size()) {
    table_ = UndistortTable(camera_, img.size());
    table_size_ = img.size();
  }
  const BlobFit bf = fit_blob(img, blob, camera_, table_, edges_, params_, scratch_);
  r.edge_width_px = bf.edges.edge_width_px;
  r.edge_points = bf.edges.accepted;
  if (!bf.ok) return reject(bf.reason);
  if (bf.clipped_unfitted) {
    r.sphere_shaped = fit_plausible(bf, params_);
    return reject(
        "saturated: the edge is clipped and its unclipped part could not be fitted (the Zernike size of a clipped "
        "step is biased toward the dark side)");
  }
  if (bf.clipped_look_unclear) {
    r.sphere_shaped = fit_plausible(bf, params_);
    return reject("saturated: the edge is clipped and its censored profile does not tell a shaded limb (limb_z " +
                  std::to_string(static_cast<int>(std::lround(bf.profile.limb_z))) + ", weight < 1) from a flat step");
  }
  if (bf.clipped_level > kClipHeadroom) {
    r.sphere_shaped = fit_plausible(bf, params_);  // a sphere, only clipped
    return reject("saturated: the edge is clipped (its step would reach grey level " +
                  std::to_string(static_cast<int>(std::lround(bf.clipped_level))) +
                  " > 255), the size from the unclipped part is an extrapolation");
  }
  publish_fit(bf.fit, scratch_, collect_edges_, r);
  const BlobContext cx{camera_, params_, scratch_};
  if (!fit_plausible(bf, params_))
    return reject(bf.shade_weight > 0
                      ? "fit residual " + std::to_string(bf.fit.rms_px) + " px > fit.max_rms_px (a shaded sphere)"
                  : bf.fit.structure_rms_px > params_.max_fit_rms_px
                      ? "fit residual: its shape part " + std::to_string(bf.fit.structure_rms_px) + " px (RMS " +
                            std::to_string(bf.fit.rms_px) + " px) > fit.max_rms_px"
                      : "fit residual: RMS " + std::to_string(bf.fit.rms_px) + " px > " +
                            std::to_string(kMaxNoiseRmsShare) + " x fit.max_rms_px, no usable edge");
  if (const double rho = 0.5 * (bf.fit.ellipse.a + bf.fit.ellipse.b); rho < kMinImageRadiusPx)
    return reject("too small: image radius " + std::to_string(rho) + " px < " + std::to_string(kMinImageRadiusPx) +
                  " px, where the centre's sigma no longer holds");
  if (const double rho = 0.5 * (bf.fit.ellipse.a + bf.fit.ellipse.b), lo = window_min_radius_px(bf.edges);
      bf.small_disc && !(bf.size_sd_px > 0) && rho < lo)
    return reject("too small for the edge operator: image radius " + std::to_string(rho) + " px < " +
                  std::to_string(lo) + " px, where the curvature model of its " +
                  std::to_string(bf.edges.window_px + 2) + " px window ends, and " +
                  (!params_.profile_refine ? std::string("edges.profile_refine is off")
                   : bf.arc.occluded       ? std::string("a partly hidden rim cannot be sized by its profile")
                                           : std::string("the profile's step fit failed")));
  SphereSolution sol;
  CenterMethod method = params_.center_method;
  bool from_arc = false;
  if (std::string why = solve_blob(cx, blob, bf, sol, method, from_arc, r); !why.empty()) return reject(std::move(why));
  r.sphere_shaped = true;
  // The rim share measured (published): the free arc's, and for an
  // edge-search blob at most the share of the circumference that had a sphere
  // edge. The gates differ: an object hiding the rim here, a rim without
  // contrast in the segmentation (segmentation.min_rim_fraction).
  r.free_rim = std::min(bf.arc.free_fraction, blob.from_edges ? blob.rim_fraction : 1.0);
  if (bf.arc.free_fraction < params_.min_free_rim - kFreeShareResolution)
    return reject("partially occluded: only " +
                  std::to_string(static_cast<int>(std::lround(100 * bf.arc.free_fraction))) +
                  " % of the rim is free (< " +
                  std::to_string(static_cast<int>(std::lround(100 * params_.min_free_rim))) + " %)");
  SphereSigma sg;
  if (std::string why = blob_sigma(cx, bf, sol, method, from_arc, sg); !why.empty()) return reject(std::move(why));
  r.sigma_px = sg.sigma_px;
  r.sigma_mm = sg.sigma_mm;
  r.sigma_3d_mm = sg.sigma_3d_mm;
  r.cov_mm = sg.cov_mm;
  if (!(sg.sigma_3d_mm <= params_.max_sigma_mm))
    return reject("too uncertain: 3D 1 sigma " + std::to_string(sg.sigma_3d_mm) + " mm > sphere.max_sigma_mm");
  r.valid = true;
  m.spheres.push_back(r);
  track_blob(cx, std::move(blob), bf, tracked);  // blob is not used after this
  return true;
}

// The fast path (Otsu on the decimated frame) holds for uniform backgrounds.
// When its blobs all fail the plausibility tests (or too few pass), the
// background is not uniform: search the silhouette edges instead, keep what
// the fast path measured validly and drop its rejected blobs (pieces of the
// background). And the other way round when edges came first and found nothing.
void Pipeline::second_search(const cv::Mat& img, FoundBlobs& found, Measurement& m, std::vector<Blob>& tracked) {
  const auto valid_count = [&] {
    return static_cast<int>(
        std::count_if(m.spheres.begin(), m.spheres.end(), [](const SphereResult& s) { return s.valid; }));
  };
  const auto shaped_count = [&] {
    return static_cast<int>(
        std::count_if(m.spheres.begin(), m.spheres.end(), [](const SphereResult& s) { return s.sphere_shaped; }));
  };
  const int want = std::max(1, params_.expected_spheres);
  if (params_.segment.edge_search != EdgeSearch::automatic || valid_count() >= want) return;
  std::vector<Blob> more = found.used_edges ? segment_frame(img, params_.segment) : segment_edges(img, params_.segment);
  carry_widths(more);
  // A sphere the first search rejected as clipped stays clipped: the edge
  // search's levels are medians of steps read under blur and can miss it (a
  // backlit sphere before a panel clipped at 255, blur 3-4 px: its edge blob
  // read 249 and was measured as a plain step, 20-80 sigma off, valid).
  for (Blob& b : more)
    for (const SphereResult& r : m.spheres)
      if (!r.valid && r.reason.rfind("saturated", 0) == 0 &&
          cv::norm(r.center_px - b.center_px) < 0.5 * std::max(b.radius_px, 4.0)) {
        (b.bright ? b.level_in : b.level_out) = 255;
        break;
      }
  const int first_valid = valid_count(), first_shaped = shaped_count();
  std::vector<SphereResult> first = std::move(m.spheres);
  std::vector<Blob> first_tracked = std::move(tracked);
  m.spheres.clear();
  tracked.clear();
  for (Blob& b : more) measure_blob(img, b, m, tracked);
  const int second_valid = valid_count();
  const bool second_is_edges = !found.used_edges;
  if (second_valid > first_valid) {
    // The second search found more: its report replaces the first's whole
    // (so every sphere is tracked the way it was found), and the next cold
    // search starts with it.
    edges_first_ = second_is_edges;
    found.blobs = std::move(more);
    found.used_edges = second_is_edges;
    // The first search's spheres that were rejected as spheres (partially
    // occluded, too uncertain: reasons about real spheres) stay in the report
    // unless the second reports the same sphere; they used to vanish with the
    // first report (at 42 % hidden, 9 of 20 spheres reported neither valid
    // nor rejected).
    const std::size_t second_count = m.spheres.size();
    for (SphereResult& r : first) {
      if (r.valid || !r.sphere_shaped) continue;
      const double near = 0.5 * std::max(r.ellipse.a, 4.0);
      const bool same = std::any_of(m.spheres.begin(), m.spheres.begin() + static_cast<std::ptrdiff_t>(second_count),
                                    [&](const SphereResult& o) { return cv::norm(o.center_px - r.center_px) < near; });
      if (!same) m.spheres.push_back(std::move(r));
    }
  } else if (!(first_valid == 0 && second_is_edges && !m.spheres.empty() && shaped_count() >= first_shaped)) {
    // Otherwise the first search's report stands, unless neither found a
    // valid sphere and the edge search has candidates: its reasons (a rim too
    // short, a radius outside the range) are about the real thing, the fast
    // path's about pieces of floor and wall - except where the fast path's
    // rejected more spheres that were sphere-shaped (too uncertain, occluded:
    // reasons about real spheres too).
    m.spheres = std::move(first);
    tracked = std::move(first_tracked);
  }
}

Measurement Pipeline::measure(const Frame& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  Measurement m;
  m.frame = frame.meta;
  const auto finish = [&]() -> Measurement {
    m.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return std::move(m);
  };
  if (std::string why = frame_error(frame); !why.empty()) {
    m.status = MeasureStatus::error;
    m.error = std::move(why);
    // A bad image (not a frame flagged bad by capture) also ends tracking.
    if (frame.meta.status == FrameStatus::ok) prior_.clear();
    return finish();
  }
  const cv::Mat& img = frame.image;
  FoundBlobs found = find_blobs(img);
  std::vector<Blob> tracked;
  for (Blob& blob : found.blobs) measure_blob(img, blob, m, tracked);
  if (found.cold) second_search(img, found, m, tracked);
  // Tracking is only trusted while every blob of the frame was measured; the
  // edge search's rejected candidates are round things that are not the
  // sphere, checked again at every full search instead of every frame.
  if (tracked.size() == found.blobs.size() || (found.used_edges && !tracked.empty()))
    prior_ = std::move(tracked);
  else
    prior_.clear();
  ids_.identify(m);
  m.status = m.spheres.empty() ? MeasureStatus::no_sphere : MeasureStatus::ok;
  return finish();
}

}  // namespace sphered
