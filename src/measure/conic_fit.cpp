#include "measure/conic_fit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string>

#include <Eigen/Dense>

namespace sphered {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool finite(cv::Point2d p) { return std::isfinite(p.x) && std::isfinite(p.y); }

}  // namespace

// ---------------------------------------------------------------------------
// Orthogonal distance

namespace {

// The ellipse in a form ready for per-point work: centre, a-axis direction,
// semi-axes with a >= b > 0.
struct Frame {
  double cx, cy, cs, sn, a, b;
  double ia, ib;  // 1/a, 1/b
};

inline void foot_first_quadrant(double a, double b, double inv_a, double inv_b, double y0, double y1, double& x0,
                                double& x1);

std::optional<Frame> make_frame(const Ellipse& e) {
  if (!(e.a > 0) || !(e.b > 0) || !std::isfinite(e.a) || !std::isfinite(e.b) || !std::isfinite(e.cx) ||
      !std::isfinite(e.cy) || !std::isfinite(e.angle_deg))
    return std::nullopt;
  const double th = e.angle_deg * std::numbers::pi / 180.0;
  Frame f{e.cx, e.cy, std::cos(th), std::sin(th), e.a, e.b, 0, 0};
  if (f.a < f.b) {  // tolerate a < b: rotate the frame by 90 degrees
    std::swap(f.a, f.b);
    const double c0 = f.cs;
    f.cs = -f.sn;
    f.sn = c0;
  }
  f.ia = 1.0 / f.a;
  f.ib = 1.0 / f.b;
  return f;
}

// Foot point of (y0, y1), both >= 0, on x0^2/a^2 + x1^2/b^2 = 1, a >= b > 0.
// Eberly's formulation: x_i = e_i^2 y_i / (t + e_i^2) where t is the root of
// G(t) = (a y0/(t+a^2))^2 + (b y1/(t+b^2))^2 - 1, which is strictly decreasing
// and convex on t > -b^2. We iterate on s = t + b^2 (the distance from the
// pole) so that roots close to the pole - interior points near the major axis -
// keep full relative precision. Newton from the left of the root converges
// monotonically and a Newton step from the right lands on the left; the lower
// bound lo <= root keeps every iterate clear of the pole. The start value is
// exact for circles and accurate to O(eccentricity * distance) otherwise, so
// near-circular ellipses (our usual case) need one or two steps.
inline void foot_first_quadrant(double a, double b, double inv_a, double inv_b, double y0, double y1, double& x0,
                                double& x1) {
  const double a2 = a * a, b2 = b * b, e2 = a2 - b2;
  if (y1 > 0) {
    if (y0 > 0) {
      const double ay = a * y0, by = b * y1;
      const double lo = std::max(ay - e2, by);  // > 0
      const double ga = y0 * inv_a * inv_a, gb = y1 * inv_b * inv_b;
      const double q2 = y0 * ga + y1 * gb;  // (y0/a)^2 + (y1/b)^2
      const double nn = ga * ga + gb * gb;
      double s = (std::sqrt(q2) - 1.0) * q2 / nn + b2;
      if (!(s > lo)) s = lo;
      double ia = 0, ib = 0;
      for (int it = 0; it < 100; ++it) {
        ia = 1.0 / (s + e2);
        ib = 1.0 / s;
        const double r0 = ay * ia, r1 = by * ib;
        const double g = r0 * r0 + r1 * r1 - 1.0;
        const double dg = -2.0 * (r0 * r0 * ia + r1 * r1 * ib);
        double sn = s - g / dg;
        if (!(sn > lo)) sn = lo;  // also catches NaN
        const double step = sn - s;
        s = sn;
        // Quadratic convergence on the scale of s: once a step is below 1e-8
        // of s the remaining error is below rounding. The reciprocals at the
        // new s follow to first order, 1/(s+h) = (1/s)(1 - h/s), with a
        // relative error (h/s)^2 < 1e-16: no further divisions.
        if (std::abs(step) <= 1e-8 * s) {
          ia *= 1.0 - step * ia;
          ib *= 1.0 - step * ib;
          break;
        }
        if (it == 99) {
          ia = 1.0 / (s + e2);
          ib = 1.0 / s;
        }
      }
      x0 = a2 * y0 * ia;
      x1 = b2 * y1 * ib;
    } else {
      x0 = 0;
      x1 = b;
    }
  } else {
    // On the major axis: interior points close to the centre have their foot
    // off the axis (two symmetric solutions; take the upper one).
    const double numer = a * y0, denom = a2 - b2;
    if (numer < denom) {
      const double xd = numer / denom;
      x0 = a * xd;
      x1 = b * std::sqrt(std::max(0.0, 1.0 - xd * xd));
    } else {
      x0 = a;
      x1 = 0;
    }
  }
}

// Everything the fit needs about one point: signed orthogonal distance
// (positive outside), unit outward normal at the foot point and the foot
// point's unit-circle parameter u with foot = c + L u, L = R diag(a,b) R^T.
using FootInfo = detail::FitPointInfo;

template <bool kWithJacobian>
FootInfo foot_info(const Frame& f, double px, double py) {
  const double dx = px - f.cx, dy = py - f.cy;
  const double u = dx * f.cs + dy * f.sn;
  const double v = -dx * f.sn + dy * f.cs;
  double x0 = 0, x1 = 0;
  foot_first_quadrant(f.a, f.b, f.ia, f.ib, std::abs(u), std::abs(v), x0, x1);
  const double fu = std::copysign(x0, u), fv = std::copysign(x1, v);
  const double eu = u - fu, ev = v - fv;
  double d = std::sqrt(eu * eu + ev * ev);
  const double qu = u * f.ia, qv = v * f.ib;
  if (qu * qu + qv * qv < 1.0) d = -d;
  FootInfo r{d, 0, 0, 0, 0};
  if constexpr (kWithJacobian) {
    const double cu = fu * f.ia, cv = fv * f.ib;  // unit circle, frame coords
    // Outward normal ~ gradient (x/a^2, y/b^2) at the foot point (frame coords).
    double gx = cu * f.ia, gy = cv * f.ib;
    const double ig = 1.0 / std::sqrt(gx * gx + gy * gy);
    gx *= ig;
    gy *= ig;
    r.nx = gx * f.cs - gy * f.sn;
    r.ny = gx * f.sn + gy * f.cs;
    r.ux = cu * f.cs - cv * f.sn;
    r.uy = cu * f.sn + cv * f.cs;
  }
  return r;
}

double segment_distance(double half_len, double u, double v) {
  const double du = std::max(0.0, std::abs(u) - half_len);
  return std::hypot(du, v);
}

}  // namespace

double ellipse_distance(const Ellipse& e, cv::Point2d p) {
  if (!finite(p)) return kNaN;
  if (auto f = make_frame(e)) return std::abs(foot_info<false>(*f, p.x, p.y).d);
  // Degenerate limits: b = 0 is the segment along the a-axis, a = b = 0 the centre.
  if (e.a >= 0 && e.b >= 0 && std::isfinite(e.a) && std::isfinite(e.b) && std::isfinite(e.angle_deg)) {
    const double th = e.angle_deg * std::numbers::pi / 180.0;
    const double dx = p.x - e.cx, dy = p.y - e.cy;
    const double u = dx * std::cos(th) + dy * std::sin(th);
    const double v = -dx * std::sin(th) + dy * std::cos(th);
    return e.a >= e.b ? segment_distance(e.a, u, v) : segment_distance(e.b, v, u);
  }
  return kNaN;
}

// ---------------------------------------------------------------------------
// Direct least squares (Fitzgibbon, Pilu & Fisher 1999; Halir & Flusser 1998)

namespace {

enum class DirectStatus { ok, too_few, collinear, no_ellipse, degenerate };

const char* describe(DirectStatus s) {
  switch (s) {
    case DirectStatus::ok: return "ok";
    case DirectStatus::too_few: return "too few points (need at least 6 with positive weight)";
    case DirectStatus::collinear: return "degenerate: points are (nearly) collinear or coincident";
    case DirectStatus::no_ellipse: return "not an ellipse: no eigenvector satisfies 4AC - B^2 > 0";
    case DirectStatus::degenerate: return "degenerate: the fitted conic is not a real ellipse";
  }
  return "?";
}

// Which points a direct fit uses, and with what weight: weights (may be null)
// and mask (may be null) select and weight points; non-finite points never count.
struct PointWeights {
  std::span<const cv::Point2d> pts;
  const double* w;
  const std::uint8_t* mask;
  double operator()(std::size_t i) const {
    if (mask && !mask[i]) return 0.0;
    return w ? w[i] : 1.0;
  }
  bool used(std::size_t i, double& wi) const {
    wi = (*this)(i);
    return wi > 0 && finite(pts[i]);
  }
};

// u = s (x - m): zero weighted mean, unit RMS radius.
struct Normalisation {
  double mx = 0, my = 0, s = 0, sw = 0;
};

// Pass 1: weighted mean and RMS radius (normalisation keeps the 4th-order
// moments of pixel coordinates ~1e3 well inside double precision).
DirectStatus normalisation(const PointWeights& pw, Normalisation& nm) {
  const std::size_t n = pw.pts.size();
  double sw = 0, sx = 0, sy = 0;
  std::size_t used = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double wi = 0;
    if (!pw.used(i, wi)) continue;
    sw += wi;
    sx += wi * pw.pts[i].x;
    sy += wi * pw.pts[i].y;
    ++used;
  }
  if (used < 6 || !(sw > 0) || !std::isfinite(sw)) return DirectStatus::too_few;
  const double mx = sx / sw, my = sy / sw;
  double sr = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double wi = 0;
    if (!pw.used(i, wi)) continue;
    const double dx = pw.pts[i].x - mx, dy = pw.pts[i].y - my;
    sr += wi * (dx * dx + dy * dy);
  }
  if (!(sr > 0) || !std::isfinite(sr)) return DirectStatus::collinear;
  nm = {mx, my, 1.0 / std::sqrt(sr / sw), sw};
  return DirectStatus::ok;
}

// The scatter matrices of the design matrices D1 = [u^2 uv v^2], D2 = [u v 1]
// in normalised coordinates: S1 = D1^T D1, S2 = D1^T D2, S3 = D2^T D2.
struct Scatter {
  Eigen::Matrix3d S1, S2, S3;
};

// Pass 2: the 15 moments behind the scatter matrices.
DirectStatus scatter(const PointWeights& pw, const Normalisation& nm, Scatter& sc) {
  const std::size_t n = pw.pts.size();
  const double mx = nm.mx, my = nm.my, s = nm.s;
  double m40 = 0, m31 = 0, m22 = 0, m13 = 0, m04 = 0, m30 = 0, m21 = 0, m12 = 0, m03 = 0, m20 = 0, m11 = 0, m02 = 0,
         m10 = 0, m01 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double wi = 0;
    if (!pw.used(i, wi)) continue;
    const double u = s * (pw.pts[i].x - mx), v = s * (pw.pts[i].y - my);
    const double uu = u * u, uv = u * v, vv = v * v;
    m40 += wi * uu * uu;
    m31 += wi * uu * uv;
    m22 += wi * uu * vv;
    m13 += wi * uv * vv;
    m04 += wi * vv * vv;
    m30 += wi * uu * u;
    m21 += wi * uu * v;
    m12 += wi * u * vv;
    m03 += wi * vv * v;
    m20 += wi * uu;
    m11 += wi * uv;
    m02 += wi * vv;
    m10 += wi * u;
    m01 += wi * v;
  }
  const double m00 = nm.sw;
  // Collinearity test on the normalised covariance (unit trace by construction).
  {
    const double cxx = m20 / m00, cxy = m11 / m00, cyy = m02 / m00;
    const double tr = cxx + cyy, det = cxx * cyy - cxy * cxy;
    if (!(det > 1e-12 * tr * tr)) return DirectStatus::collinear;
  }
  sc.S1 << m40, m31, m22, m31, m22, m13, m22, m13, m04;
  sc.S2 << m30, m21, m20, m21, m12, m11, m12, m03, m02;
  sc.S3 << m20, m11, m10, m11, m02, m01, m10, m01, m00;
  return DirectStatus::ok;
}

// Halir-Flusser: the constrained eigenproblem reduced to 3x3. The conic in
// normalised coordinates.
DirectStatus solve_reduced(const Scatter& sc, Conic& cu) {
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(sc.S3);
  if (ldlt.info() != Eigen::Success) return DirectStatus::collinear;
  const Eigen::Matrix3d T = -ldlt.solve(sc.S2.transpose());
  const Eigen::Matrix3d M = sc.S1 + sc.S2 * T;  // reduced scatter matrix
  // C1^{-1} M with C1 = [[0,0,2],[0,-1,0],[2,0,0]].
  Eigen::Matrix3d Mc;
  Mc.row(0) = M.row(2) / 2;
  Mc.row(1) = -M.row(1);
  Mc.row(2) = M.row(0) / 2;
  const Eigen::EigenSolver<Eigen::Matrix3d> es(Mc);
  if (es.info() != Eigen::Success) return DirectStatus::no_ellipse;
  // Exactly one eigenvector has 4ac - b^2 > 0 in theory; rounding can make the
  // others hover around zero, so take the one with the largest normalised value.
  int best = -1;
  double best_cond = 0;
  Eigen::Vector3d a1;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3cd vc = es.eigenvectors().col(k);
    Eigen::Vector3d v = vc.real();
    if (vc.imag().norm() > 1e-9 * vc.norm()) continue;
    const double nv = v.squaredNorm();
    if (!(nv > 0)) continue;
    const double cond = (4 * v[0] * v[2] - v[1] * v[1]) / nv;
    if (cond > best_cond) {
      best_cond = cond;
      best = k;
      a1 = v;
    }
  }
  if (best < 0 || !(best_cond > 1e-12)) return DirectStatus::no_ellipse;
  const Eigen::Vector3d a2 = T * a1;
  cu = Conic{a1[0], a1[1], a1[2], a2[0], a2[1], a2[2]};
  return DirectStatus::ok;
}

// Back to input coordinates (u = s (x - m)  <=>  x = u / s + m), scaled to
// A + C = 1, checked to be a real ellipse.
DirectStatus to_input_coordinates(const Conic& cu, const Normalisation& nm, Conic& out) {
  Conic cx = cu.transformed({-nm.s * nm.mx, -nm.s * nm.my}, 1.0 / nm.s);
  if (!all_finite(cx)) return DirectStatus::degenerate;
  const double tr = cx.A + cx.C;
  if (!(std::abs(tr) > 0)) return DirectStatus::degenerate;
  cx = scaled(cx, 1.0 / tr);
  if (!cx.is_ellipse() || !cx.ellipse()) return DirectStatus::degenerate;
  out = cx;
  return DirectStatus::ok;
}

DirectStatus direct_fit(std::span<const cv::Point2d> pts, const double* w, const std::uint8_t* mask, Conic& out) {
  const PointWeights pw{pts, w, mask};
  Normalisation nm;
  Scatter sc;
  Conic cu;
  DirectStatus st = normalisation(pw, nm);
  if (st == DirectStatus::ok) st = scatter(pw, nm, sc);
  if (st == DirectStatus::ok) st = solve_reduced(sc, cu);
  if (st == DirectStatus::ok) st = to_input_coordinates(cu, nm, out);
  return st;
}

}  // namespace

std::optional<Conic> fit_conic_direct(std::span<const cv::Point2d> pts, std::span<const double> weights) {
  if (!weights.empty() && weights.size() != pts.size()) return std::nullopt;
  Conic c;
  if (direct_fit(pts, weights.empty() ? nullptr : weights.data(), nullptr, c) != DirectStatus::ok) return std::nullopt;
  return c;
}

// ---------------------------------------------------------------------------
// Robust fit: reject-and-refit on orthogonal residuals, then Levenberg-Marquardt
// on the orthogonal distances.

namespace {

// Ellipse as c + L u (|u| = 1) with L symmetric positive definite. Unlike
// (a, b, angle) this has no singularity at circles, where the angle is undefined.
struct Params {
  double cx, cy, l11, l12, l22;
};

Params params_from(const Ellipse& e) {
  const double th = e.angle_deg * std::numbers::pi / 180.0;
  const double cs = std::cos(th), sn = std::sin(th);
  return {e.cx, e.cy, e.a * cs * cs + e.b * sn * sn, (e.a - e.b) * cs * sn, e.a * sn * sn + e.b * cs * cs};
}

std::optional<Ellipse> ellipse_from(const Params& p) {
  const double half_tr = (p.l11 + p.l22) / 2;
  const double rr = std::hypot((p.l11 - p.l22) / 2, p.l12);
  Ellipse e;
  e.cx = p.cx;
  e.cy = p.cy;
  e.a = half_tr + rr;
  e.b = half_tr - rr;
  if (!(e.b > 0) || !std::isfinite(e.a) || !std::isfinite(e.cx) || !std::isfinite(e.cy)) return std::nullopt;
  e.angle_deg = wrap_angle_deg(0.5 * std::atan2(2 * p.l12, p.l11 - p.l22) * 180.0 / std::numbers::pi);
  return e;
}

// Gauss-Newton normal equations of the signed distances, accumulated in plain
// sums (the lower triangle of J^T J, then J^T d).
struct Normal {
  double h[15] = {};
  double g[5] = {};
  double cost = 0;
  Eigen::Matrix<double, 5, 5> JtJ() const {
    Eigen::Matrix<double, 5, 5> m;
    int k = 0;
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j <= i; ++j) m(i, j) = m(j, i) = h[k++];
    return m;
  }
  Eigen::Matrix<double, 5, 1> Jtd() const { return Eigen::Map<const Eigen::Matrix<double, 5, 1>>(g); }
};

// One pass over the points: FootInfo of every finite point (the Jacobian part
// only when needed). Non-finite points get d = NaN and are never used.
void evaluate(std::span<const cv::Point2d> pts, const std::vector<std::uint8_t>& finite_mask, const Frame& f,
              bool with_jacobian, std::vector<FootInfo>& info) {
  info.resize(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (!finite_mask[i])
      info[i] = {kNaN, 0, 0, 0, 0};
    else if (with_jacobian)
      info[i] = foot_info<true>(f, pts[i].x, pts[i].y);
    else
      info[i] = foot_info<false>(f, pts[i].x, pts[i].y);
  }
}

Normal accumulate(const std::vector<FootInfo>& info, const std::vector<std::uint8_t>& mask) {
  // Written out: a generic 5x5 rank-1 update loop costs several times more.
  double h00 = 0, h10 = 0, h11 = 0, h20 = 0, h21 = 0, h22 = 0, h30 = 0, h31 = 0, h32 = 0, h33 = 0, h40 = 0, h41 = 0,
         h42 = 0, h43 = 0, h44 = 0;
  double g0 = 0, g1 = 0, g2 = 0, g3 = 0, g4 = 0, cost = 0;
  const std::size_t n = info.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (!mask[i]) continue;
    const FootInfo& fi = info[i];
    // d = n . (p - c - L u): dd/dbeta = -n . dx/dbeta for beta = (cx, cy, l11, l12, l22).
    // Accumulated with j = +n . dx/dbeta; the sign goes into g.
    const double j0 = fi.nx, j1 = fi.ny, j2 = fi.nx * fi.ux, j3 = fi.nx * fi.uy + fi.ny * fi.ux, j4 = fi.ny * fi.uy;
    h00 += j0 * j0;
    h10 += j1 * j0;
    h11 += j1 * j1;
    h20 += j2 * j0;
    h21 += j2 * j1;
    h22 += j2 * j2;
    h30 += j3 * j0;
    h31 += j3 * j1;
    h32 += j3 * j2;
    h33 += j3 * j3;
    h40 += j4 * j0;
    h41 += j4 * j1;
    h42 += j4 * j2;
    h43 += j4 * j3;
    h44 += j4 * j4;
    g0 -= j0 * fi.d;
    g1 -= j1 * fi.d;
    g2 -= j2 * fi.d;
    g3 -= j3 * fi.d;
    g4 -= j4 * fi.d;
    cost += fi.d * fi.d;
  }
  Normal ne;
  const double h[15] = {h00, h10, h11, h20, h21, h22, h30, h31, h32, h33, h40, h41, h42, h43, h44};
  const double g[5] = {g0, g1, g2, g3, g4};
  std::copy(h, h + 15, ne.h);
  std::copy(g, g + 5, ne.g);
  ne.cost = cost;
  return ne;
}

// MAD-based inlier decision over all finite points. The median and the MAD are
// taken on at most ~512 evenly spaced residuals (the points run along the
// contour, so this samples it uniformly): the threshold then carries ~6 %
// sampling noise, immaterial for a 3.5 sigma cut, and the two selections stay
// off the hot path for large point sets.
int robust_mask(const std::vector<FootInfo>& d, const std::vector<std::uint8_t>& finite_mask, int n_finite,
                const FitParams& prm, std::vector<double>& scratch, std::vector<std::uint8_t>& mask) {
  scratch.clear();
  const int stride = std::max(1, (n_finite + 511) / 512);
  int k = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (!finite_mask[i]) continue;
    if (k == 0) scratch.push_back(d[i].d);
    if (++k == stride) k = 0;
  }
  if (scratch.empty()) return 0;
  auto median = [&](std::vector<double>& v) {
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
  };
  const double med = median(scratch);
  for (double& r : scratch) r = std::abs(r - med);
  const double mad = median(scratch);
  const double thr = std::max(prm.outlier_sigma * 1.4826 * mad, prm.outlier_floor_px);
  int count = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const bool in = finite_mask[i] && std::abs(d[i].d - med) <= thr;
    mask[i] = in ? 1 : 0;
    count += in ? 1 : 0;
  }
  return count;
}

double inlier_rms(const std::vector<FootInfo>& d, const std::vector<std::uint8_t>& mask, int& count) {
  double s = 0;
  count = 0;
  for (std::size_t i = 0; i < d.size(); ++i)
    if (mask[i]) {
      s += d[i].d * d[i].d;
      ++count;
    }
  return count ? std::sqrt(s / count) : 0.0;
}

// One fit's working state: the points, their finiteness and the current
// inlier set, the residuals of the current ellipse, and the scratch.
struct RobustState {
  std::span<const cv::Point2d> pts;
  const FitParams& prm;
  FitScratch& ws;
  int need = 0;  // minimum inliers
  int n_finite = 0;
  Conic conic;
  Ellipse ell;
};

// Direct fit on the current mask, then the residuals of every point against it.
DirectStatus direct_fit_and_evaluate(RobustState& st, bool jac, std::string& why) {
  const DirectStatus ds = direct_fit(st.pts, nullptr, st.ws.mask.data(), st.conic);
  if (ds != DirectStatus::ok) {
    why = describe(ds);
    return ds;
  }
  st.ell = *st.conic.ellipse();
  const auto frame = make_frame(st.ell);
  if (!frame) {
    why = "degenerate: fitted ellipse has a zero axis";
    return DirectStatus::degenerate;
  }
  evaluate(st.pts, st.ws.finite_mask, *frame, jac, st.ws.info);
  return DirectStatus::ok;
}

// Reject and refit until the inlier set is stable. Residuals are measured
// against the current fit for every point, so a point rejected by an early,
// outlier-pulled fit can come back. When the geometric refinement follows, a
// change of a handful of points is left to it (its first step absorbs it and
// it re-checks the set at convergence): that saves a pass over the points in
// the common case of clean edges with a few tail residuals.
// Returns false with `why` set (too few inliers, or a failed refit).
bool reject_and_refit(RobustState& st, bool jac, std::string& why, int& too_few) {
  auto& ws = st.ws;
  const std::size_t n = st.pts.size();
  for (int round = 0; round < std::max(1, st.prm.max_rounds); ++round) {
    const int cnt = robust_mask(ws.info, ws.finite_mask, st.n_finite, st.prm, ws.scratch, ws.new_mask);
    if (cnt < st.need) {
      too_few = cnt;
      return false;
    }
    int changed = 0;
    for (std::size_t i = 0; i < n; ++i) changed += ws.new_mask[i] != ws.mask[i];
    if (changed == 0) break;
    ws.mask.swap(ws.new_mask);
    if (st.prm.geometric_refine && changed <= std::max(2, st.n_finite / 200)) break;
    if (direct_fit_and_evaluate(st, jac, why) != DirectStatus::ok) return false;
  }
  return true;
}

// Levenberg-Marquardt on the signed orthogonal distances. The algebraic fit
// is a close start, so Gauss-Newton steps are normally accepted at once;
// the damping only engages on a failed step. An undamped step below 1e-4
// of the ellipse size is applied without another pass over the points and
// ends the iteration: from there the Gauss-Newton model is accurate to
// O(step^2 / size) plus the residual-curvature term O(step * rms / size),
// i.e. ~1e-6 px for a 100 px sphere, far below the edge noise. One pass
// over the points is then enough for clean edges.
void refine_geometric(RobustState& st) {
  auto& ws = st.ws;
  Ellipse& ell = st.ell;
  Params beta = params_from(ell);
  Normal ne = accumulate(ws.info, ws.mask);
  double mu = 0;
  int mask_changes = 0;
  const double tol = 1e-4 * std::max(1.0, ell.a);
  for (int it = 0; it < 50; ++it) {
    Eigen::Matrix<double, 5, 5> H = ne.JtJ();
    const double dmax = H.diagonal().maxCoeff();
    for (int k = 0; k < 5; ++k) H(k, k) += mu * H(k, k) + 1e-15 * dmax;
    const Eigen::Matrix<double, 5, 1> delta = -H.ldlt().solve(ne.Jtd());
    if (!delta.allFinite()) break;
    const Params cand{beta.cx + delta[0], beta.cy + delta[1], beta.l11 + delta[2], beta.l12 + delta[3],
                      beta.l22 + delta[4]};
    const double step = delta.cwiseAbs().maxCoeff();
    const auto cand_ell = ellipse_from(cand);
    if (!cand_ell) {
      mu = std::max(10 * mu, 1e-3);
      continue;
    }
    if (step <= tol && mu == 0) {
      // Converged: apply the last step; the residuals of the previous
      // evaluation stand (they move by less than the step). Check that the inlier set agrees with the
      // refined ellipse; if not, continue on the corrected set.
      beta = cand;
      ell = *cand_ell;
      const int cnt = robust_mask(ws.info, ws.finite_mask, st.n_finite, st.prm, ws.scratch, ws.new_mask);
      if (cnt >= st.need && ws.new_mask != ws.mask && mask_changes < st.prm.max_rounds) {
        ++mask_changes;
        ws.mask.swap(ws.new_mask);
        ne = accumulate(ws.info, ws.mask);
        continue;
      }
      break;
    }
    evaluate(st.pts, ws.finite_mask, *make_frame(*cand_ell), true, ws.trial);
    const Normal ne_trial = accumulate(ws.trial, ws.mask);
    if (ne_trial.cost <= ne.cost * (1 + 1e-12)) {
      beta = cand;
      ell = *cand_ell;
      ws.info.swap(ws.trial);
      ne = ne_trial;
      mu *= 0.1;
      if (mu < 1e-9) mu = 0;
    } else {
      mu = std::max(10 * mu, 1e-3);
      if (mu > 1e8) break;  // no descent possible: keep the current (best) estimate
    }
  }
  st.conic = conic_from_ellipse(ell);
  st.conic = scaled(st.conic, 1.0 / (st.conic.A + st.conic.C));
}

// Edge points per unit of rim over which their noise stays correlated,
// measured (docs/accuracy.md): the improved operator's 7x7 / 9x9 windows on
// a blurred edge give tau ~ kCorrLengthPx * (points per px of rim).
constexpr double kCorrLengthPx = 4.0;
// Batch length of the per-fit estimate, well above that correlation length.
constexpr double kBatchPx = 20.0;
// Weight, in batches, of the measured value against the per-fit estimate.
constexpr double kPriorBatches = 8.0;

// Covariance of the parameters from the inliers' Jacobian and residuals
// (see EllipseFit::param_cov).
void fit_covariance(RobustState& st, EllipseFit& out) {
  auto& ws = st.ws;
  if (!st.prm.geometric_refine) {
    // The algebraic path evaluated without the Jacobian: one more pass.
    const auto frame = make_frame(st.ell);
    if (!frame) return;
    evaluate(st.pts, ws.finite_mask, *frame, true, ws.info);
  }
  const Normal ne = accumulate(ws.info, ws.mask);
  const Eigen::Matrix<double, 5, 5> H = ne.JtJ();
  const Eigen::LDLT<Eigen::Matrix<double, 5, 5>> ldlt(H);
  if (ldlt.info() != Eigen::Success) return;
  const Eigen::Matrix<double, 5, 5> Hinv = ldlt.solve(Eigen::Matrix<double, 5, 5>::Identity());
  if (!Hinv.allFinite() || !(Hinv.diagonal().minCoeff() > 0)) return;
  int n = 0;
  double ss = 0;
  const double rho = 0.5 * (st.ell.a + st.ell.b);
  const double rim = 2 * std::numbers::pi * rho;
  const double window_scale = std::max(1.0, st.prm.edge_window_px / 7.0);
  const int batches = std::max(1, static_cast<int>(rim / (kBatchPx * window_scale)));
  constexpr int kSectors = 72;
  std::array<double, 256> bsum{};
  std::array<int, 256> bcount{};
  std::array<std::uint8_t, kSectors> covered{};
  for (std::size_t i = 0; i < ws.info.size(); ++i) {
    if (!ws.mask[i]) continue;
    const FootInfo& fi = ws.info[i];
    ++n;
    ss += fi.d * fi.d;
    const double t = (std::atan2(fi.uy, fi.ux) + std::numbers::pi) / (2 * std::numbers::pi);  // [0, 1]
    const int b = std::min(batches - 1, static_cast<int>(t * batches));
    if (b < static_cast<int>(bsum.size())) {
      bsum[static_cast<std::size_t>(b)] += fi.d;
      ++bcount[static_cast<std::size_t>(b)];
    }
    covered[static_cast<std::size_t>(std::min(kSectors - 1, static_cast<int>(t * kSectors)))] = 1;
  }
  if (n <= 5 || !(ss > 0)) return;
  const int used_batches = std::min(batches, static_cast<int>(bsum.size()));
  double sb = 0;
  for (int b = 0; b < used_batches; ++b) sb += bsum[static_cast<std::size_t>(b)] * bsum[static_cast<std::size_t>(b)];
  const double tau_fit = sb / ss;  // batch means: var(sum of a batch) = m s^2 tau
  const double tau_model = std::max(1.0, kCorrLengthPx * window_scale * n / rim);
  const double tau =
      std::max(1.0, (used_batches * tau_fit + kPriorBatches * tau_model) / (used_batches + kPriorBatches));
  const double s2 = ss / (n - 5);
  const Eigen::Matrix<double, 5, 5> cov = s2 * tau * Hinv;
  Eigen::Map<Eigen::Matrix<double, 5, 5, Eigen::RowMajor>>(out.param_cov.data()) = cov;
  out.noise_px = std::sqrt(s2);
  out.corr_points = tau;
  // The residual's structure: each batch's mean squared, less what white
  // noise of the operator's correlation gives a mean of its size.
  double structure = 0;
  int nb = 0;
  for (int b = 0; b < used_batches; ++b) {
    const int m = bcount[static_cast<std::size_t>(b)];
    if (m < 3) continue;
    const double mean = bsum[static_cast<std::size_t>(b)] / m;
    structure += mean * mean - s2 * std::min<double>(m, tau_model) / m;
    ++nb;
  }
  out.structure_rms_px = nb > 0 ? std::sqrt(std::max(0.0, structure / nb)) : std::sqrt(s2);
  int c = 0;
  for (auto v : covered) c += v;
  out.arc_coverage = static_cast<double>(c) / kSectors;
}

}  // namespace

EllipseParams ellipse_params(const Ellipse& e) {
  const Params p = params_from(e);
  return {p.cx, p.cy, p.l11, p.l12, p.l22};
}

std::optional<Ellipse> ellipse_from_params(const EllipseParams& p) {
  return ellipse_from(Params{p[0], p[1], p[2], p[3], p[4]});
}

EllipseFit fit_ellipse_robust(std::span<const cv::Point2d> pts, const FitParams& prm, FitScratch& ws) {
  EllipseFit out;
  const std::size_t n = pts.size();
  out.inlier_mask.assign(n, 0);
  RobustState st{pts, prm, ws, std::max(6, prm.min_points), 0, {}, {}};
  auto fail = [&](const std::string& why) {
    out.ok = false;
    out.reason = why;
    return out;
  };
  auto too_few_inliers = [&](int cnt, int of) {
    return fail("too few inliers: " + std::to_string(cnt) + " of " + std::to_string(of) + ", need " +
                std::to_string(st.need));
  };

  ws.finite_mask.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i)
    if (finite(pts[i])) {
      ws.finite_mask[i] = 1;
      ++st.n_finite;
    }
  if (st.n_finite < st.need)
    return fail("too few points: " + std::to_string(st.n_finite) + " usable, need " + std::to_string(st.need));

  ws.mask = ws.finite_mask;
  ws.new_mask.assign(n, 0);
  const bool jac = prm.geometric_refine;
  std::string why;
  if (direct_fit_and_evaluate(st, jac, why) != DirectStatus::ok) return fail(why);
  int too_few = -1;
  if (!reject_and_refit(st, jac, why, too_few)) return too_few >= 0 ? too_few_inliers(too_few, st.n_finite) : fail(why);
  if (prm.geometric_refine) refine_geometric(st);

  int cnt = 0;
  out.rms_px = inlier_rms(ws.info, ws.mask, cnt);
  if (cnt < st.need) return too_few_inliers(cnt, st.n_finite);
  out.ok = true;
  out.reason.clear();
  out.conic = st.conic;
  out.ellipse = st.ell;
  out.inliers = cnt;
  out.inlier_mask.assign(ws.mask.begin(), ws.mask.end());
  fit_covariance(st, out);
  return out;
}

EllipseFit fit_ellipse_robust(std::span<const cv::Point2d> pts, const FitParams& params) {
  FitScratch ws;
  return fit_ellipse_robust(pts, params, ws);
}

}  // namespace sphered
