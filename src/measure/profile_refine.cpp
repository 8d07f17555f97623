#include "measure/profile_refine.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>

namespace sphered {

UndistortTable::UndistortTable(const CameraModel& cam, cv::Size size, int step)
    : step_(step), inv_step_(1.0 / step) {
  if (step < 1 || step > 64) throw std::invalid_argument("UndistortTable: step must be 1..64 px");
  identity_ = !cam.has_distortion();
  if (identity_) {
    // Still mark as built: the identity needs no table.
    map_ = cv::Mat(1, 1, CV_64FC2, cv::Scalar(0, 0));
    return;
  }
  const int nx = size.width / step + 2, ny = size.height / step + 2;
  map_.create(ny, nx, CV_64FC2);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const cv::Point2d u = cam.undistort_pixel({double(i * step), double(j * step)});
      map_.at<cv::Vec2d>(j, i) = {u.x, u.y};
    }
}

cv::Point2d UndistortTable::operator()(double x, double y) const {
  if (identity_) return {x, y};
  const double gx = std::clamp(x * inv_step_, 0.0, double(map_.cols - 1) - 1e-9);
  const double gy = std::clamp(y * inv_step_, 0.0, double(map_.rows - 1) - 1e-9);
  const int i = static_cast<int>(gx), j = static_cast<int>(gy);
  const double fx = gx - i, fy = gy - j;
  const cv::Vec2d a = map_.at<cv::Vec2d>(j, i), b = map_.at<cv::Vec2d>(j, i + 1);
  const cv::Vec2d c = map_.at<cv::Vec2d>(j + 1, i), d = map_.at<cv::Vec2d>(j + 1, i + 1);
  const cv::Vec2d v = (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy;
  return {v[0], v[1]};
}

void UndistortTable::row_in_cell(int x0, int y, int n, cv::Point2d* out) const {
  if (identity_) {
    for (int k = 0; k < n; ++k) out[k] = {double(x0 + k), double(y)};
    return;
  }
  const int i = std::min(x0 / step_, map_.cols - 2), j = std::min(y / step_, map_.rows - 2);
  const double fy = (y - j * step_) * inv_step_;
  const cv::Vec2d a = map_.at<cv::Vec2d>(j, i), b = map_.at<cv::Vec2d>(j, i + 1);
  const cv::Vec2d c = map_.at<cv::Vec2d>(j + 1, i), d = map_.at<cv::Vec2d>(j + 1, i + 1);
  const cv::Vec2d left = a * (1 - fy) + c * fy, right = b * (1 - fy) + d * fy;
  const double fx0 = (x0 - i * step_) * inv_step_;
  const cv::Vec2d v0 = left * (1 - fx0) + right * fx0, dv = (right - left) * inv_step_;
  for (int k = 0; k < n; ++k) out[k] = {v0[0] + k * dv[0], v0[1] + k * dv[1]};
}

namespace {

// g_p(x) = integral_0^inf t^p phi(x - t) dt: a limb term t^p blurred by a unit
// Gaussian, tabulated on [-8, 24] (t = s^2 removes the sqrt singularity);
// beyond the table the first two terms of its asymptotic series,
// x^p (1 + p (p - 1) / (2 x^2)), are good to < 1e-5 relative.
// A sphere's limb profile, u px inside the silhouette of image radius rho:
//   cos(surface angle) = sqrt(2u/rho) sqrt(1 - u / (2 rho))
//                      = sqrt(2u/rho) (1 - u/(4 rho) - u^2/(32 rho^2) - u^3/(128 rho^3) - ...),
// so the ramp is B sqrt(u) times that series, every coefficient fixed by rho
// (no free parameter). Four terms are good to 1e-4 of the ramp within 0.4 rho
// and 5e-4 at 0.6 rho; two terms were already 1.4e-3 off at 0.2 rho, which
// both biased the size (-0.0015 px at 600 mm) and kept the fit shallow.
// The blurred step Phi(x) shares the table: the fit evaluates all five at the
// same x, so one index computation serves them (linear interpolation error
// ~1e-5 relative for every column).
class ProfileTable {
 public:
  struct Values {
    double phi, ramp;  // Phi(x); the limb ramp in units of B sqrt(sigma)
  };
  ProfileTable() {
    const int n = static_cast<int>((x1 - x0) / h) + 1;
    v_.resize(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
      const double x = x0 + k * h;
      const double smax = std::sqrt(std::max(0.0, x) + 9.0);
      const int m = 400;
      const double ds = smax / m;
      Node acc{};
      for (int q = 0; q <= m; ++q) {  // Simpson on s in [0, smax]; t^(k + 1/2) = s t^k
        const double s = q * ds, t = s * s;
        const double f = 2 * s * std::exp(-0.5 * (x - t) * (x - t)) / std::sqrt(2 * M_PI) *
                         (q == 0 || q == m ? 1 : (q % 2 ? 4 : 2)) * s;
        acc.g[0] += f;
        acc.g[1] += f * t;
        acc.g[2] += f * t * t;
        acc.g[3] += f * t * t * t;
      }
      Node& out = v_[static_cast<std::size_t>(k)];
      out.phi = 0.5 * std::erfc(-x / std::sqrt(2.0));
      for (int p = 0; p < 4; ++p) out.g[p] = acc.g[p] * ds / 3;
    }
  }
  // q = sigma / rho: the series above with t = u / sigma, each term's table
  // scaled by its power of q.
  Values operator()(double x, double q) const {
    if (x <= x0) return {0, 0};
    if (x >= x1) {
      double g[4];
      for (int p = 0; p < 4; ++p) {
        const double pw = p + 0.5;
        g[p] = std::pow(x, pw) * (1 + pw * (pw - 1) / (2 * x * x));
      }
      return {1, series(g, q)};
    }
    const double gx = (x - x0) * inv_h;
    const auto k = static_cast<std::size_t>(gx);
    const double f = gx - static_cast<double>(k);
    const Node &a = v_[k], &b = v_[k + 1];
    double g[4];
    for (int p = 0; p < 4; ++p) g[p] = a.g[p] + f * (b.g[p] - a.g[p]);
    return {a.phi + f * (b.phi - a.phi), series(g, q)};
  }

 private:
  static constexpr double x0 = -8, x1 = 24, h = 0.02, inv_h = 1 / h;
  struct Node {
    double phi = 0;
    double g[4] = {0, 0, 0, 0};  // g_0.5 .. g_3.5
  };
  static double series(const double* g, double q) { return g[0] - q * (g[1] / 4 + q * (g[2] / 32 + q * g[3] / 128)); }
  std::vector<Node> v_;
};

const ProfileTable& profile_table() {
  static const ProfileTable t;
  return t;
}

struct Bin {
  double d = 0, i = 0, w = 0;
  double sw = 0;  // sqrt(w): the fit's row weight
};

// Signed radial distance of undistorted points to an ellipse (+ outside),
// along the ray from its centre: for the near-circles spheres make, the
// orthogonal distance to ~1e-3 px. NaN at the centre. Per-pixel hot loop on
// shaded spheres: one division, the rest multiplications by inverses.
class RadialDistance {
 public:
  explicit RadialDistance(const Ellipse& e)
      : cx_(e.cx), cy_(e.cy), c_(std::cos(e.angle_deg * M_PI / 180)), s_(std::sin(e.angle_deg * M_PI / 180)),
        inv_a_(1 / e.a), inv_b_(1 / e.b) {}
  double operator()(cv::Point2d u) const {
    const double dx = u.x - cx_, dy = u.y - cy_;
    const double xr = c_ * dx + s_ * dy, yr = -s_ * dx + c_ * dy;
    const double ea = xr * inv_a_, eb = yr * inv_b_;
    const double rho = std::sqrt(ea * ea + eb * eb), len = std::sqrt(dx * dx + dy * dy);
    if (rho <= 1e-9) return std::numeric_limits<double>::quiet_NaN();
    return len - len / rho;
  }

 private:
  double cx_, cy_, c_, s_, inv_a_, inv_b_;
};

// Trimmed mean: dust on the edge or leftover impulses in a bin must not drag
// the profile (a plain mean would), and it resolves finer than a median of
// 8-bit values. `trim` is the fraction dropped at each end: the interquartile
// mean (0.25) keeps ~83 % of the mean's efficiency on Gaussian noise, 0.1
// keeps ~94 % (see the callers for which they use).
double trimmed_mean(std::vector<std::uint8_t>& v, double trim) {
  // Exact, by counting: 8-bit values make a 256-bin histogram cheaper than
  // selecting the quantiles (the wide pass pools ~100 values per bin).
  const auto lo = static_cast<std::size_t>(static_cast<double>(v.size()) * trim), hi = v.size() - lo;
  std::array<std::uint32_t, 256> count{};
  for (const std::uint8_t x : v) ++count[x];
  double acc = 0;
  std::size_t rank = 0;  // values below the current level
  for (int level = 0; level < 256 && rank < hi; ++level) {
    const std::size_t c = count[static_cast<std::size_t>(level)];
    if (!c) continue;
    // Ranks [rank, rank + c) hold this level; keep those inside [lo, hi).
    const std::size_t a = std::max(rank, lo), b = std::min(rank + c, hi);
    if (b > a) acc += static_cast<double>(level) * static_cast<double>(b - a);
    rank += c;
  }
  return acc / static_cast<double>(hi - lo);
}

// Variable projection: for given (shift, sigma) the best (bg, A, B) in closed
// form; returns the weighted residuals.
struct Model {
  const std::vector<Bin>& bins;
  double rho;  // image radius of the sphere, px
  Eigen::Vector3d lin{0, 0, 0};
  bool eval(double shift, double sigma, Eigen::VectorXd& r) {
    // Normal equations of the 3 linear parameters (well conditioned: the
    // columns are O(1) per unit weight), no per-call allocation beyond r.
    const std::size_t n = bins.size();
    r.resize(static_cast<Eigen::Index>(n));
    cols.resize(n);
    const double ss = std::sqrt(sigma), inv_sigma = 1 / sigma, q = sigma / rho;
    const ProfileTable& table = profile_table();
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      const Bin& bin = bins[k];
      const ProfileTable::Values t = table((shift - bin.d) * inv_sigma, q);
      const Eigen::Vector3d m(bin.sw, bin.sw * t.phi, bin.sw * ss * t.ramp);
      cols[k] = m;
      A.noalias() += m * m.transpose();
      b += (bin.sw * bin.i) * m;
    }
    lin = A.ldlt().solve(b);
    if (!lin.allFinite()) return false;
    for (std::size_t k = 0; k < n; ++k) r(static_cast<Eigen::Index>(k)) = bins[k].sw * bins[k].i - cols[k].dot(lin);
    return true;
  }
  std::vector<Eigen::Vector3d> cols;
};

}  // namespace

namespace {

// Pools the pixels with signed distance d in (-reach_in, reach_out) to the
// ellipse into 0.1 px bins, each summarised by its `trim`-trimmed mean.
// for_each_pixel(add) calls add(pixel, its undistorted position) for each.
template <class ForEachPixel>
ProfileFit fit_profile(const cv::Mat& gray, cv::Point origin, const Ellipse& e, double reach_in, double reach_out,
                       double trim, ForEachPixel&& for_each_pixel) {
  ProfileFit out;
  if (e.a <= 0 || e.b <= 0) return out;
  constexpr double kBin = 0.1;
  const int nbins = std::max(1, static_cast<int>(std::ceil((reach_in + reach_out) / kBin)));
  thread_local std::vector<Bin> acc;
  thread_local std::vector<std::vector<std::uint8_t>> values;
  acc.assign(static_cast<std::size_t>(nbins), Bin{});
  values.resize(static_cast<std::size_t>(nbins));
  for (auto& v : values) v.clear();
  const RadialDistance distance(e);
  const double inv_bin = 1 / kBin;
  for_each_pixel([&](cv::Point p, cv::Point2d undistorted) {
    const cv::Point q = p - origin;
    if (q.x < 0 || q.y < 0 || q.x >= gray.cols || q.y >= gray.rows) return;
    const double d = distance(undistorted);
    if (!(d > -reach_in && d < reach_out)) return;  // also NaN (the centre)
    const auto k = std::min(static_cast<std::size_t>((d + reach_in) * inv_bin), static_cast<std::size_t>(nbins - 1));
    acc[k].d += d;
    acc[k].w += 1;
    values[k].push_back(gray.at<std::uint8_t>(q));
    ++out.samples;
  });
  // A bin is a profile sample only if most of the circumference contributes
  // to it: where the band bulges (a dust speck notches the threshold contour)
  // a bin at the band's reach would hold only the speck's surroundings, and a
  // dark patch there reads as limb darkening.
  thread_local std::vector<double> counts;
  counts.clear();
  for (const Bin& b : acc)
    if (b.w > 0) counts.push_back(b.w);
  double min_w = 4;
  if (!counts.empty()) {
    const auto mid = counts.begin() + static_cast<std::ptrdiff_t>(counts.size() / 2);
    std::nth_element(counts.begin(), mid, counts.end());
    min_w = std::max(min_w, 0.25 * *mid);
  }
  std::vector<Bin> bins;
  for (std::size_t k = 0; k < acc.size(); ++k)
    if (acc[k].w >= min_w)
      bins.push_back({acc[k].d / acc[k].w, trimmed_mean(values[k], trim), acc[k].w, std::sqrt(acc[k].w)});
  if (bins.size() < static_cast<std::size_t>(nbins / 3)) return out;

  Model model{bins, 0.5 * (e.a + e.b), Eigen::Vector3d::Zero(), {}};
  double shift = 0, sigma = 1.0;
  Eigen::VectorXd r, r1, r2;
  if (!model.eval(shift, sigma, r)) return out;
  double cost = r.squaredNorm(), lambda = 1e-3;
  for (int it = 0; it < 40; ++it) {
    const double h = 1e-4;
    if (!model.eval(shift + h, sigma, r1) || !model.eval(shift, sigma + h, r2)) return out;
    Eigen::MatrixXd J(r.size(), 2);
    J.col(0) = (r1 - r) / h;
    J.col(1) = (r2 - r) / h;
    Eigen::Matrix2d H = J.transpose() * J;
    const Eigen::Vector2d g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      Eigen::Matrix2d Hl = H;
      Hl.diagonal() *= 1 + lambda;
      const Eigen::Vector2d step = -Hl.ldlt().solve(g);
      const double ns = std::clamp(shift + step(0), -1.5, 1.5), nsig = std::clamp(sigma + step(1), 0.3, 4.0);
      Eigen::VectorXd rn;
      if (model.eval(ns, nsig, rn) && rn.squaredNorm() < cost) {
        const double dshift = std::abs(ns - shift) + std::abs(nsig - sigma);
        shift = ns;
        sigma = nsig;
        r = rn;
        cost = r.squaredNorm();
        lambda *= 0.3;
        improved = true;
        if (dshift < 1e-7) it = 1000;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  model.eval(shift, sigma, r);
  double wsum = 0;
  for (const Bin& b : bins) wsum += b.w;
  out.ok = std::abs(shift) < 1.5 && sigma > 0.3 && sigma < 4.0;
  out.shift_px = shift;
  out.sigma_px = sigma;
  out.background = model.lin(0);
  out.step = model.lin(1);
  out.ramp = model.lin(2);
  out.rms = std::sqrt(r.squaredNorm() / wsum);
  return out;
}

}  // namespace

ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, std::span<const cv::Point> band,
                                  const Ellipse& e, const UndistortTable& undistort) {
  // Interquartile: where a speck notches the contour the band bulges inward,
  // so the bins at the band's depth can be a fifth speck.
  return fit_profile(gray, origin, e, 4.5, 4.5, 0.25, [&](auto&& add) {
    for (const cv::Point& p : band) add(p, undistort(p.x, p.y));
  });
}

ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, cv::Rect region, const Ellipse& e,
                                  const UndistortTable& undistort, double reach_in_px, double reach_out_px) {
  // Only the ring within reach of the silhouette matters: blocks of one
  // undistortion-table cell (8 x 8 px) whose centre is further than the reach
  // + 7 px (half the block diagonal, 5.7 px, with room for the undistortion's
  // local scale) from the ellipse are skipped whole, which leaves out most of
  // a large sphere's interior. Within a cell the undistorted positions of a
  // row are an arithmetic sequence: one table lookup per block row.
  const int kBlock = undistort.step();
  const RadialDistance distance(e);
  const auto far_from_ring = [&](double x, double y) {
    const double d = distance(undistort(x, y));
    return d < -(reach_in_px + 7.0) || d > reach_out_px + 7.0;
  };
  const int x_end = region.x + region.width, y_end = region.y + region.height;
  // Every region pixel in reach enters, so a speck is the same small share of
  // every bin it touches: 10 % trimming suffices, and the size on shaded
  // spheres is noise-limited, so the efficiency counts (sd -4 % at 600 mm).
  return fit_profile(gray, origin, e, reach_in_px, reach_out_px, 0.10, [&](auto&& add) {
    std::array<cv::Point2d, 64> row;  // undistortion tables have steps of at most 64 px
    for (int by = std::max(0, region.y) / kBlock * kBlock; by < y_end; by += kBlock) {
      const int y0 = std::max(by, region.y), ye = std::min(by + kBlock, y_end);
      for (int bx = std::max(0, region.x) / kBlock * kBlock; bx < x_end; bx += kBlock) {
        const int x0 = std::max(bx, region.x), xe = std::min(bx + kBlock, x_end);
        if (x0 >= xe || far_from_ring(0.5 * (x0 + xe - 1), 0.5 * (y0 + ye - 1))) continue;
        for (int y = y0; y < ye; ++y) {
          undistort.row_in_cell(x0, y, xe - x0, row.data());
          for (int x = x0; x < xe; ++x) add(cv::Point(x, y), row[static_cast<std::size_t>(x - x0)]);
        }
      }
    }
  });
}

void warm_up_profile_tables() { profile_table(); }

bool ProfileFit::shaded() const {
  // The ramp's rise over the first 3 px inside the limb, relative to the step.
  return ok && step != 0 && std::abs(ramp * std::sqrt(3.0) / step) > kShadedRampRatio;
}

Ellipse apply_profile_shift(const Ellipse& e, const ProfileFit& f) {
  if (!f.shaded()) return e;
  // A blurred convex edge reads sigma^2 / (2 rho) inside its true position.
  const double rho = 0.5 * (e.a + e.b);
  const double grow = f.shift_px + f.sigma_px * f.sigma_px / (2 * rho);
  Ellipse out = e;
  out.a += grow;
  out.b += grow;
  return out;
}

}  // namespace sphered
