#include "measure/arc_select.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace sphered {

namespace {

constexpr double kPi = std::numbers::pi;

// Signed orthogonal residual (+ outside) and the parameter angle of p on e.
void residual_and_angle(const Ellipse& e, cv::Point2d p, double& d, double& angle) {
  const double th = e.angle_deg * kPi / 180.0;
  const double dx = p.x - e.cx, dy = p.y - e.cy;
  const double u = dx * std::cos(th) + dy * std::sin(th), v = -dx * std::sin(th) + dy * std::cos(th);
  const double q = (u / e.a) * (u / e.a) + (v / e.b) * (v / e.b);
  d = ellipse_distance(e, p) * (q < 1 ? -1.0 : 1.0);
  angle = std::atan2(v / e.b, u / e.a);
}

double median(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// The share of the rim the excluded sectors hide, from the junctions
// themselves rather than whole sectors: a sector at a junction holds rim and
// chord, and counting it whole put a 61 %-free rim at 59.7-61.1 % (one sector
// is 1.4 % at K = 72), either side of sphere.min_free_rim at random. A run of
// excluded sectors starts half-way between the last rim point (residual
// above -thr) before its first chord point (below -thr) and that chord point,
// searched over the run's first sector and its neighbours (mirrored at its
// end); where a run's end holds no chord point, at the sector's edge.
double hidden_share(const std::vector<std::uint8_t>& run, const std::vector<int>& sector,
                    const std::vector<double>& arc, const std::vector<double>& resid, double thr, int K) {
  const double w = 2 * kPi / K;
  const auto wrap = [](double a) { return a - 2 * kPi * std::floor(a / (2 * kPi)); };
  const auto in = [&](int k) { return run[static_cast<std::size_t>((k % K + K) % K)] != 0; };
  double hidden = 0;
  for (int k0 = 0; k0 < K; ++k0) {
    if (!in(k0) || in(k0 - 1)) continue;  // k0 starts a run
    int len = 1;
    while (len < K && in(k0 + len)) ++len;
    if (len >= K) return 1.0;
    const int k1 = k0 + len - 1;
    // Angles relative to the sector before the run, so that the run and its
    // neighbours read as one increasing interval.
    const double base = -kPi + ((k0 - 1 + K) % K) * w;
    const auto rel = [&](std::size_t i) { return wrap(arc[i] - base); };
    const auto near = [&](std::size_t i, int ka, int kb) {
      for (int k = ka; k <= kb; ++k)
        if (sector[i] == (k % K + K) % K) return true;
      return false;
    };
    double start = w, end = (len + 1) * w;  // the sector edges
    double first_chord = std::numeric_limits<double>::infinity(), last_chord = -1;
    for (std::size_t i = 0; i < sector.size(); ++i) {
      if (sector[i] < 0) continue;
      if (near(i, k0 - 1, k0 + 1) && resid[i] < -thr) first_chord = std::min(first_chord, rel(i));
      if (near(i, k1 - 1, k1 + 1) && resid[i] < -thr) last_chord = std::max(last_chord, rel(i));
    }
    if (std::isfinite(first_chord)) {
      double rim = -1;
      for (std::size_t i = 0; i < sector.size(); ++i)
        if (sector[i] >= 0 && near(i, k0 - 1, k0 + 1) && resid[i] >= -thr && rel(i) < first_chord)
          rim = std::max(rim, rel(i));
      start = rim >= 0 ? 0.5 * (rim + first_chord) : first_chord;
    }
    if (last_chord >= 0) {
      double rim = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < sector.size(); ++i)
        if (sector[i] >= 0 && near(i, k1 - 1, k1 + 1) && resid[i] >= -thr && rel(i) > last_chord)
          rim = std::min(rim, rel(i));
      end = std::isfinite(rim) ? 0.5 * (rim + last_chord) : last_chord;
    }
    hidden += std::max(0.0, end - start);
  }
  return std::min(1.0, hidden / (2 * kPi));
}

}  // namespace

ArcSelection select_free_arc(std::span<const cv::Point2d> pts, EllipseFit& fit, const FitParams& prm, FitScratch& ws,
                             double edge_width_px, std::vector<cv::Point2d>& masked) {
  ArcSelection out;
  if (!fit.ok) return out;
  const std::size_t n = pts.size();
  const double rho = 0.5 * (fit.ellipse.a + fit.ellipse.b);
  // Sectors of ~4 px of rim (12-72 of them): fine enough to follow a
  // junction, coarse enough to hold a few points each.
  const int K = std::clamp(static_cast<int>(2 * kPi * rho / 4.0), 12, 72);
  // A sector disagrees when its median residual is far outside what the
  // edge noise allows: 0.3 px or 4 point sigmas (the chord of an occluder
  // leaves the rim at a steep angle, so it passes this within a pixel or two
  // of the junction).
  std::vector<std::vector<double>> res(static_cast<std::size_t>(K));
  std::vector<int> sector(n, -1);
  std::vector<double> arc(n, 0), resid(n, 0);
  std::vector<std::uint8_t> bad(static_cast<std::size_t>(K)), drop(n, 0), last_drop;
  // Junction margin along the rim: the 9x9 window's half width, a pixel of
  // the band's reach, and the blur's tail.
  const double margin_px = 6.0 + 3.0 * std::max(0.0, edge_width_px);
  EllipseFit current = fit;
  bool searched = false, refitted = false;
  int last_excluded = -1;
  for (int iter = 0; iter < 6; ++iter) {
    for (auto& r : res) r.clear();
    // The first pass reads the residuals the fit left in its scratch (every
    // finite point against the final ellipse; the angle is the foot point's on
    // the unit circle, rotated with the ellipse, which only turns the sectors):
    // the unoccluded case - nearly every sphere - costs no extra pass of
    // foot-point solves. Refits drop points, so later passes recompute.
    const bool reuse = iter == 0 && ws.info.size() == n;
    for (std::size_t i = 0; i < n; ++i) {
      sector[i] = -1;
      if (!std::isfinite(pts[i].x) || !std::isfinite(pts[i].y)) continue;
      double d = 0, a = 0;
      if (reuse) {
        const auto& fi = ws.info[i];
        if (!std::isfinite(fi.d)) continue;
        d = fi.d;
        a = std::atan2(fi.uy, fi.ux);
      } else {
        residual_and_angle(current.ellipse, pts[i], d, a);
      }
      const int k = std::min(K - 1, static_cast<int>((a + kPi) / (2 * kPi) * K));
      sector[i] = k;
      arc[i] = a;
      resid[i] = d;
      res[static_cast<std::size_t>(k)].push_back(d);
    }
    // The scale of disagreement is the typical sector's, not the fit's RMS:
    // an occluder's chord can hold so many points that the first fit takes
    // it in (RMS of pixels), while most sectors still lie on the rim. Each
    // refit on the free arc lowers it, so the search is repeated.
    std::vector<double> med(static_cast<std::size_t>(K), 0.0), absmed;
    for (int k = 0; k < K; ++k) {
      auto& r = res[static_cast<std::size_t>(k)];
      if (r.size() < 2) continue;
      med[static_cast<std::size_t>(k)] = median(r);
      absmed.push_back(std::abs(med[static_cast<std::size_t>(k)]));
    }
    if (absmed.size() < 6) break;
    const double typical = median(absmed);
    const double thr = std::max(0.3, 5.0 * typical);
    // Within-sector scatter of the points about their sector's median: the
    // edge noise, whatever the fit. A fit whose typical sector sits several
    // of those off is bent out of shape (a long chord taken in).
    std::vector<double> dev;
    for (std::size_t i = 0; i < n; ++i) {
      if (sector[i] < 0 || res[static_cast<std::size_t>(sector[i])].size() < 3) continue;
      dev.push_back(std::abs(resid[i] - med[static_cast<std::size_t>(sector[i])]));
    }
    const double scatter = dev.size() >= 12 ? 1.4826 * median(dev) : 0.0;
    const bool bent = typical > std::max(0.1, 2.0 * scatter);
    // An object in front hides part of the disc, so the edge it leaves lies
    // inside the silhouette (residual < 0), whatever its grey level. Only
    // inward sectors count: a sphere that is not quite round (a real ball's
    // smooth bumps, 0.5-1 px both ways) read as occluded wherever it bulged
    // out, and the free-arc fit then cost the real frames' inter-camera
    // distances 2.6x (tests/app/test_real_frames.cpp; 1.7x with inward-only,
    // 2.6x with outward sectors at 3x the threshold as well). An object of
    // the sphere's own grey level merges with it and moves the edge outward:
    // that is left to the fit residual and shape tests.
    for (int k = 0; k < K; ++k)
      bad[static_cast<std::size_t>(k)] =
          res[static_cast<std::size_t>(k)].size() >= 2 && -med[static_cast<std::size_t>(k)] > thr;
    // Where the chord runs deep inside the disc (near the centre) its points
    // are few per sector, and a sector can hold fewer than two: such empty
    // sectors between disagreeing ones are part of the occluder. Left out,
    // they split its run into pieces too short to count, and their chord
    // points bent the refit (fit residual 3-4 px, the sphere lost, at 39 %).
    // A chord's points per sector go with its distance from the centre, so
    // sectors run empty only where it passes near the centre, deep inside
    // (its middle lies 0.66 rho inside at 39 % hidden, 0.55 at 35 %): only
    // between sectors at least 0.3 rho inside. A real ball's rim has no edge
    // in its own shadow, and beside it the fit in hand can sit 0.1 rho off a
    // rim that is still there (tests/app/test_real_frames.cpp: joined across
    // such gaps, three frames left too little rim to an ellipse, too
    // uncertain).
    for (int k = 0; k < K; ++k) {
      if (res[static_cast<std::size_t>(k)].size() >= 2) continue;
      int before = 1, after = 1;
      while (before < K && res[static_cast<std::size_t>((k - before + K) % K)].size() < 2) ++before;
      while (after < K && res[static_cast<std::size_t>((k + after) % K)].size() < 2) ++after;
      const auto kb = static_cast<std::size_t>((k - before + K) % K), ka = static_cast<std::size_t>((k + after) % K);
      if (before < K && bad[kb] && bad[ka] && med[kb] < -0.3 * rho && med[ka] < -0.3 * rho)
        bad[static_cast<std::size_t>(k)] = 1;
    }
    // Only runs of >= 3 disagreeing sectors are an occluder; isolated ones
    // (a speck, an impulse) are the MAD rejection's business.
    std::vector<std::uint8_t> run(static_cast<std::size_t>(K), 0);
    int excluded_sectors = 0;
    for (int k = 0; k < K; ++k) {
      if (!bad[static_cast<std::size_t>(k)]) continue;
      int len = 0;
      while (len < K && bad[static_cast<std::size_t>((k + len) % K)]) ++len;
      int back = 0;
      while (back < K && bad[static_cast<std::size_t>((k - back - 1 + K) % K)]) ++back;
      if (len + back >= 3) run[static_cast<std::size_t>(k)] = 1;
    }
    for (int k = 0; k < K; ++k) excluded_sectors += run[static_cast<std::size_t>(k)];
    if (excluded_sectors == 0) {
      if (bent && !searched) {
        // Find the rim that agrees with itself: leave out each of 12
        // windows of 45 % of the rim in turn, fit the rest, and keep the fit
        // that most points (the left-out ones included) lie on. The next
        // pass then cuts the occluder's sectors precisely against it.
        searched = true;
        const int len = static_cast<int>(std::ceil(0.45 * K));
        const double tol = std::max(0.3, 4.0 * scatter);
        int best_score = -1;
        EllipseFit best;
        for (int w = 0; w < 12; ++w) {
          const int start = w * K / 12;
          masked.assign(pts.begin(), pts.end());
          for (std::size_t i = 0; i < n; ++i)
            if (sector[i] >= 0 && (sector[i] - start + K) % K < len)
              masked[i] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
          EllipseFit cand = fit_ellipse_robust(masked, prm, ws);
          if (!cand.ok) continue;
          int score = 0;
          for (std::size_t i = 0; i < n; ++i) {
            if (sector[i] < 0) continue;
            double d = 0, a = 0;
            residual_and_angle(cand.ellipse, pts[i], d, a);
            score += std::abs(d) < tol;
          }
          if (score > best_score) best_score = score, best = std::move(cand);
        }
        if (best_score > 0) {
          current = std::move(best);
          continue;
        }
      }
      if (!refitted) return ArcSelection{};  // nothing disagrees: the fit stands unchanged
      break;
    }
    // Angular distance of each point to the nearest excluded sector's edge.
    const double sector_w = 2 * kPi / K;
    // The occluder's edge runs on outside the silhouette along the chord, so
    // rim points near a junction see it in their windows until the rim has
    // moved a window's reach away from that line; the rim leaves it at the
    // chord's half-angle (pi x the hidden share), slowly for small occluders.
    const double half_angle = std::max(0.2, kPi * excluded_sectors / K);
    const double margin_rad = margin_px / std::sin(std::min(half_angle, kPi / 2)) / std::max(rho, 1.0);
    // Only excluded sectors within the margin (plus one) of a point's own
    // sector can hold a junction it is near.
    const int reach = std::min(K / 2, static_cast<int>(std::ceil(margin_rad / sector_w)) + 1);
    int dropped = 0;
    for (std::size_t i = 0; i < n; ++i) {
      drop[i] = 0;
      if (sector[i] < 0) continue;
      if (run[static_cast<std::size_t>(sector[i])]) {
        drop[i] = 1;
      } else {
        for (int dk = -reach; dk <= reach && !drop[i]; ++dk) {
          const int k = ((sector[i] + dk) % K + K) % K;
          if (!run[static_cast<std::size_t>(k)]) continue;
          const double lo = -kPi + k * sector_w, hi = lo + sector_w;
          double da =
              std::min(std::abs(std::remainder(arc[i] - lo, 2 * kPi)), std::abs(std::remainder(arc[i] - hi, 2 * kPi)));
          if (da < margin_rad) drop[i] = 1;
        }
      }
      dropped += drop[i];
    }
    // The same points dropped as for the fit in hand: the refit would be that
    // fit again (the robust fit is deterministic), so the search has settled.
    if (refitted && drop == last_drop && excluded_sectors == last_excluded) break;
    last_drop = drop;
    last_excluded = excluded_sectors;
    masked.assign(pts.begin(), pts.end());
    for (std::size_t i = 0; i < n; ++i)
      if (drop[i]) masked[i] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
    EllipseFit refit = fit_ellipse_robust(masked, prm, ws);
    if (!refit.ok) {
      fit.ok = false;
      fit.reason = "free arc: " + refit.reason;
      out.occluded = true;
      out.free_fraction = 0;
      return out;
    }
    out.occluded = true;
    refitted = true;
    out.excluded_points = dropped;
    // The free share: the rim outside the junctions (hidden_share), the
    // junction margins included. They are rim that is free but unusable; the
    // rule (PipelineParams::min_free_rim) is about the rim the object hides.
    out.free_fraction = 1.0 - hidden_share(run, sector, arc, resid, thr, K);
    current = std::move(refit);
  }
  if (!refitted) return ArcSelection{};
  fit = std::move(current);
  return out;
}

}  // namespace sphered
