#include "measure/profile_refine.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>

namespace sphered {

UndistortTable::UndistortTable(const CameraModel& cam, cv::Size size, int step) : step_(step), inv_step_(1.0 / step) {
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

// The plain step of a disc, blurred: a disc of radius R under a unit
// Gaussian, read at distance R - a from its centre, is
//   P(a, q) = E_y[ Phi(sqrt(R^2 - y^2) - R + a) ],  y ~ N(0, 1), q = 1 / R
// (blur units): the tangential blur reaches round the curved edge. To first
// order in q this is Phi(a - q/2), the sigma^2 / (2 rho) a blurred convex edge
// reads inside its true position; the next terms are (q/2)^2 in the width and
// q^3 in the position, which stop being small on small, blurred discs (at
// blur 4 px and 11 px radius the first-order step put the range 1.6 sigma
// short). Tabulated exactly (Gauss-Hermite in y) over a in [-8, 8] and
// q in [0, 0.5], bilinear between nodes (~2e-5 of the step).
class DiscStepTable {
 public:
  DiscStepTable() {
    // Gauss-Hermite nodes for E over N(0, 1) by the Golub-Welsch eigenproblem
    // of the probabilists' Hermite recurrence.
    constexpr int kN = 48;
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(kN, kN);
    for (int i = 1; i < kN; ++i) J(i, i - 1) = J(i - 1, i) = std::sqrt(static_cast<double>(i));
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(J);
    const Eigen::VectorXd y = es.eigenvalues();
    const Eigen::VectorXd w = es.eigenvectors().row(0).transpose().array().square();
    v_.resize(static_cast<std::size_t>(kNa * kNq));
    for (int iq = 0; iq < kNq; ++iq) {
      const double q = iq * kDq;
      for (int ia = 0; ia < kNa; ++ia) {
        const double a = kA0 + ia * kDa;
        double acc = 0;
        for (int k = 0; k < kN; ++k) {
          const double yy = y(k) * q;  // y in units of R
          // Beyond the disc's width (|y| > R) the chord is empty.
          const double chord = yy * yy < 1 ? (std::sqrt(1 - yy * yy) - 1) / q : -1e9;
          acc += w(k) * 0.5 * std::erfc(-(chord + a) / std::sqrt(2.0));
        }
        v_[static_cast<std::size_t>(iq * kNa + ia)] = iq == 0 ? 0.5 * std::erfc(-a / std::sqrt(2.0)) : acc;
      }
    }
  }
  double operator()(double a, double q) const {
    if (a <= kA0) return 0;
    if (a >= kA1) return 1;
    const double ga = (a - kA0) / kDa, gq = std::clamp(q, 0.0, kQ1) / kDq;
    const int ia = std::min(static_cast<int>(ga), kNa - 2), iq = std::min(static_cast<int>(gq), kNq - 2);
    const double fa = ga - ia, fq = gq - iq;
    const double* r0 = &v_[static_cast<std::size_t>(iq * kNa + ia)];
    const double* r1 = r0 + kNa;
    return (r0[0] * (1 - fa) + r0[1] * fa) * (1 - fq) + (r1[0] * (1 - fa) + r1[1] * fa) * fq;
  }
  static constexpr double kQ1 = 0.5;  // the largest blur / radius tabulated

 private:
  static constexpr double kA0 = -8, kA1 = 8, kDa = 0.025, kDq = 0.0125;
  static constexpr int kNa = 641, kNq = 41;
  std::vector<double> v_;
};

const DiscStepTable& disc_step_table() {
  static const DiscStepTable t;
  return t;
}

using Bin = ProfileBin;

// The direction screen (fit_profile): the wide fit's pixels in kScreenDirs
// directions about the centre; a direction whose deep pixels stand out from
// the other directions' at the same depth holds something that is not the
// sphere's radial profile (a specular highlight reaching toward the limb).
constexpr int kScreenDirs = 72;
// Deep: the inner half of a reach of at least this (px); shallower fits
// (the near fit, the band) have no interior worth screening.
constexpr double kScreenMinReach = 8;
// A direction stands out beyond kScreenMads robust sds of the directions'
// excesses (and kScreenFloor grey levels: gradients and vignetting move the
// excess smoothly by a few levels); it and kScreenDilate directions either
// side (a Gaussian highlight's skirt: a highlight of sigma 0.12 rho at 0.39
// rho from the centre moved a Lambert sphere's size by 0.2 px through the
// directions within 40 degrees of its own, 8 directions) are left out.
// The screen leaves out at most kScreenMaxShare of the directions.
constexpr double kScreenMads = 6, kScreenFloor = 2.0;
constexpr int kScreenDilate = 8;
constexpr double kScreenMaxShare = 0.5;

// Direction index in [0, n) of the vector (x, y), as the skip_dirs
// convention (angles from -pi); a polynomial atan good to 0.1 degree.
inline int direction_index(double x, double y, int n) {
  const double ax = std::abs(x), ay = std::abs(y);
  const double mx = std::max(ax, ay);
  if (!(mx > 0)) return 0;
  const double z = std::min(ax, ay) / mx;
  double t = M_PI / 4 * z - z * (z - 1) * (0.2447 + 0.0663 * z);
  if (ay > ax) t = M_PI / 2 - t;
  if (x < 0) t = M_PI - t;
  if (y < 0) t = -t;
  return std::clamp(static_cast<int>((t + M_PI) / (2 * M_PI) * n), 0, n - 1);
}

double median_of(std::vector<double>& v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Least squares a + b cos t + c sin t over the directions `use` flags
// (direction k at t = -pi + 2 pi (k + 1/2) / N), and its value at k.
inline Eigen::Vector3d first_harmonic_row(int k, int n) {
  const double t = -M_PI + 2 * M_PI * (k + 0.5) / n;
  return {1, std::cos(t), std::sin(t)};
}
inline double first_harmonic_at(const Eigen::Vector3d& c, int k, int n) {
  const Eigen::Vector3d row = first_harmonic_row(k, n);
  return c(0) + c(1) * row(1) + c(2) * row(2);
}
template <std::size_t N>
Eigen::Vector3d fit_first_harmonic(const std::array<double, N>& y, const std::array<bool, N>& use) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < N; ++k) {
    if (!use[k]) continue;
    const Eigen::Vector3d row = first_harmonic_row(static_cast<int>(k), static_cast<int>(N));
    ata += row * row.transpose();
    atb += row * y[k];
  }
  return ata.ldlt().solve(atb);
}

// The direction screen over the pooled values (see kScreenDirs): leaves out
// of `values` (and the bins' counts) the pixels of the directions that stand
// out, with their neighbours. Returns how many directions it left out.
int screen_directions(std::vector<Bin>& acc, ProfileScratch& scratch, double reach_in) {
  constexpr int n = kScreenDirs;
  const int ncoarse = static_cast<int>(std::ceil(0.5 * reach_in));
  std::vector<double>& sum = scratch.cell_sum;
  std::vector<double>& cnt = scratch.cell_n;
  sum.assign(static_cast<std::size_t>(n * ncoarse), 0.0);
  cnt.assign(static_cast<std::size_t>(n * ncoarse), 0.0);
  // Fine bins of 0.1 px from -reach_in: the deep half is bins [0, 5 reach_in).
  const std::size_t deep_end = std::min(acc.size(), static_cast<std::size_t>(5 * reach_in));
  for (std::size_t k = 0; k < deep_end; ++k) {
    const std::size_t j = std::min(k / 10, static_cast<std::size_t>(ncoarse - 1));
    const auto& v = scratch.values[k];
    const auto& d = scratch.dirs[k];
    for (std::size_t i = 0; i < v.size(); ++i) {
      sum[j * n + d[i]] += v[i];
      cnt[j * n + d[i]] += 1;
    }
  }
  // Each depth's level: the median over the directions of their means.
  std::vector<double>& level = scratch.level;
  level.assign(static_cast<std::size_t>(ncoarse), 0.0);
  std::vector<double>& tmp = scratch.dir_excess;
  for (int j = 0; j < ncoarse; ++j) {
    tmp.clear();
    for (int k = 0; k < n; ++k)
      if (cnt[static_cast<std::size_t>(j * n + k)] > 0)
        tmp.push_back(sum[static_cast<std::size_t>(j * n + k)] / cnt[static_cast<std::size_t>(j * n + k)]);
    level[static_cast<std::size_t>(j)] = median_of(tmp);
  }
  std::array<double, n> excess{};
  std::array<bool, n> have{};
  for (int k = 0; k < n; ++k) {
    double s = 0, c = 0;
    for (int j = 0; j < ncoarse; ++j) {
      const std::size_t i = static_cast<std::size_t>(j * n + k);
      s += sum[i] - cnt[i] * level[static_cast<std::size_t>(j)];
      c += cnt[i];
    }
    have[static_cast<std::size_t>(k)] = c >= 4;
    excess[static_cast<std::size_t>(k)] = c > 0 ? s / c : 0;
  }
  // Less the smooth part: a light gradient or vignetting across the sphere
  // is a first harmonic of a few levels round it. Fitted by least squares
  // over the directions within 3 robust sds of it, twice, from a fit to all.
  int have_n = 0;
  for (const bool h : have) have_n += h;
  if (have_n < n / 2) return 0;
  std::array<double, n> resid{};
  std::array<bool, n> use = have;
  double limit = 0;
  for (int pass = 0; pass < 3; ++pass) {
    const Eigen::Vector3d c = fit_first_harmonic(excess, use);
    tmp.clear();
    for (int k = 0; k < n; ++k) {
      resid[static_cast<std::size_t>(k)] = excess[static_cast<std::size_t>(k)] - first_harmonic_at(c, k, n);
      if (have[static_cast<std::size_t>(k)]) tmp.push_back(std::abs(resid[static_cast<std::size_t>(k)]));
    }
    const double sd = 1.4826 * median_of(tmp);
    limit = std::max(kScreenMads * sd, kScreenFloor);
    int kept = 0;
    for (int k = 0; k < n; ++k)
      kept += use[static_cast<std::size_t>(k)] =
          have[static_cast<std::size_t>(k)] && std::abs(resid[static_cast<std::size_t>(k)]) <= 3 * sd;
    if (kept < n / 2) return 0;
  }
  std::array<std::uint8_t, n> out{};
  int flagged = 0;
  for (int k = 0; k < n; ++k)
    if (have[static_cast<std::size_t>(k)] && std::abs(resid[static_cast<std::size_t>(k)]) > limit) {
      ++flagged;
      for (int dk = -kScreenDilate; dk <= kScreenDilate; ++dk) out[static_cast<std::size_t>((k + dk + n) % n)] = 1;
    }
  // A wide bump (a highlight's skirt over a fifth of the directions) inflates
  // the spread it is judged by (limits of 15-30 levels against a bump of 18):
  // the largest residual left is tested again against the harmonic and the
  // spread of the directions outside its own window, twice at most.
  const std::array<std::uint8_t, n> first_out = out;
  const int first_flagged = flagged;
  for (int round = 0; round < 2; ++round) {
    int peak = -1;
    for (int k = 0; k < n; ++k)
      if (have[static_cast<std::size_t>(k)] && !out[static_cast<std::size_t>(k)] &&
          (peak < 0 || std::abs(resid[static_cast<std::size_t>(k)]) > std::abs(resid[static_cast<std::size_t>(peak)])))
        peak = k;
    if (peak < 0) break;
    std::array<bool, n> fit_dirs{};
    int fit_n = 0;
    for (int k = 0; k < n; ++k) {
      const int dist = std::abs(((k - peak) % n + n + n / 2) % n - n / 2);
      fit_dirs[static_cast<std::size_t>(k)] =
          have[static_cast<std::size_t>(k)] && !out[static_cast<std::size_t>(k)] && dist > kScreenDilate;
      fit_n += fit_dirs[static_cast<std::size_t>(k)];
    }
    if (fit_n < n / 3) break;
    double peak_resid = 0, sd = 0;
    for (int pass = 0; pass < 2; ++pass) {
      const Eigen::Vector3d c = fit_first_harmonic(excess, fit_dirs);
      const auto r_at = [&](int k) { return excess[static_cast<std::size_t>(k)] - first_harmonic_at(c, k, n); };
      tmp.clear();
      for (int k = 0; k < n; ++k)
        if (fit_dirs[static_cast<std::size_t>(k)]) tmp.push_back(std::abs(r_at(k)));
      sd = 1.4826 * median_of(tmp);
      peak_resid = r_at(peak);
      for (int k = 0; k < n; ++k)
        if (fit_dirs[static_cast<std::size_t>(k)] && std::abs(r_at(k)) > 3 * sd)
          fit_dirs[static_cast<std::size_t>(k)] = false;
    }
    if (!(std::abs(peak_resid) > std::max(kScreenMads * sd, kScreenFloor))) break;
    ++flagged;
    for (int dk = -kScreenDilate; dk <= kScreenDilate; ++dk) out[static_cast<std::size_t>((peak + dk + n) % n)] = 1;
  }
  const auto count = [](const std::array<std::uint8_t, n>& f) {
    int c = 0;
    for (const std::uint8_t x : f) c += x;
    return c;
  };
  if (count(out) > kScreenMaxShare * n) {  // the second look went too far: the first one's
    out = first_out;
    flagged = first_flagged;
  }
  if (!flagged) return 0;
  const int left_out = count(out);
  if (left_out > kScreenMaxShare * n) return 0;
  for (std::size_t k = 0; k < acc.size(); ++k) {
    auto& v = scratch.values[k];
    const auto& d = scratch.dirs[k];
    std::size_t m = 0;
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!out[d[i]]) v[m++] = v[i];
    if (m == v.size()) continue;
    // The bin's mean distance kept: the directions left out cover its depth
    // as the others do.
    acc[k].d *= v.empty() ? 0.0 : static_cast<double>(m) / static_cast<double>(v.size());
    acc[k].w = static_cast<double>(m);
    v.resize(m);
  }
  return left_out;
}

// Signed radial distance of undistorted points to an ellipse (+ outside),
// along the ray from its centre: for the near-circles spheres make, the
// orthogonal distance to ~1e-3 px. NaN at the centre. Per-pixel hot loop on
// shaded spheres: one division, the rest multiplications by inverses.
class RadialDistance {
 public:
  explicit RadialDistance(const Ellipse& e)
      : cx_(e.cx),
        cy_(e.cy),
        c_(std::cos(e.angle_deg * M_PI / 180)),
        s_(std::sin(e.angle_deg * M_PI / 180)),
        inv_a_(1 / e.a),
        inv_b_(1 / e.b) {}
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
  bool limb = true;  // false: the plain blurred step (B = 0), the look test's null model
  bool eval(double shift, double sigma, Eigen::VectorXd& r) {
    // Normal equations of the 3 linear parameters (well conditioned: the
    // columns are O(1) per unit weight), no per-call allocation beyond r.
    const std::size_t n = bins.size();
    r.resize(static_cast<Eigen::Index>(n));
    cols.resize(n);
    const double ss = std::sqrt(sigma), inv_sigma = 1 / sigma, q = sigma / rho;
    const ProfileTable& table = profile_table();
    const DiscStepTable& disc = disc_step_table();
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (std::size_t k = 0; k < n; ++k) {
      const Bin& bin = bins[k];
      const double x = (shift - bin.d) * inv_sigma;
      // The limb model keeps the first-order step (its ramp is blurred across
      // the edge only; growth shift + sigma^2 / (2 rho)); the plain step is
      // the disc's exact one (growth shift).
      const Eigen::Vector3d m = limb ? [&] {
        const ProfileTable::Values t = table(x, q);
        return Eigen::Vector3d(bin.sw, bin.sw * t.phi, bin.sw * ss * t.ramp);
      }()
                                     : Eigen::Vector3d(bin.sw, bin.sw * disc(x, q), 0.0);
      cols[k] = m;
      A.noalias() += m * m.transpose();
      b += (bin.sw * bin.i) * m;
    }
    if (limb) {
      lin = A.ldlt().solve(b);
    } else {
      lin.head<2>() = A.topLeftCorner<2, 2>().ldlt().solve(b.head<2>());
      lin(2) = 0;
    }
    if (!lin.allFinite()) return false;
    for (std::size_t k = 0; k < n; ++k) r(static_cast<Eigen::Index>(k)) = bins[k].sw * bins[k].i - cols[k].dot(lin);
    return true;
  }
  std::vector<Eigen::Vector3d> cols;
};

}  // namespace

namespace {

// The widest edge the fit follows: the envelope's blur of 4 px with the
// pixel's own width and room to converge (it stops at the bound, and a fit
// stopped there is not ok).
constexpr double kMaxSigma = 6.0;

// Levenberg-Marquardt on (shift, sigma) of a variable-projection model from
// the given start; r receives the final weighted residuals.
bool fit_shift_sigma(Model& model, double& shift, double& sigma, Eigen::VectorXd& r) {
  Eigen::VectorXd r1, r2;
  if (!model.eval(shift, sigma, r)) return false;
  double cost = r.squaredNorm(), lambda = 1e-3;
  for (int it = 0; it < 40; ++it) {
    const double h = 1e-4;
    if (!model.eval(shift + h, sigma, r1) || !model.eval(shift, sigma + h, r2)) return false;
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
      const double ns = std::clamp(shift + step(0), -1.5, 1.5), nsig = std::clamp(sigma + step(1), 0.3, kMaxSigma);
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
  return model.eval(shift, sigma, r);
}

}  // namespace

namespace {

// The look decision (ProfileFit::weight): 0 = a step, 1 = a shaded limb. The
// limb model must explain the profile significantly better than a plain
// blurred step (limb_z, the F test's z) and with plausible photometry: the
// ramp rises into the sphere (same sign as the step) and by at most
// kMaxRampRise steps over the half radius (Lambert limbs at 10-90 % of the
// centre's contrast rise by 0.1-9). Between kLimbZFlat and kLimbZShaded the
// weight goes linearly from 0 to 1, so a sphere near the threshold moves by a
// fraction of the limb correction, not all of it, when the noise tips it.
double shaded_weight(const ProfileFit& f, double rho) {
  if (!f.ok || f.step == 0 || !(f.limb_z > 0)) return 0;
  const double rise = f.ramp * std::sqrt(0.5 * rho) / f.step;
  if (!(rise > 0 && rise <= ProfileFit::kMaxRampRise)) return 0;
  return std::clamp((f.limb_z - ProfileFit::kLimbZFlat) / (ProfileFit::kLimbZShaded - ProfileFit::kLimbZFlat), 0.0,
                    1.0);
}

}  // namespace

namespace {

// 1 sigma of the growth (the limb model's shift + sigma^2 / (2 rho), the plain
// disc step's shift alone) from the Jacobian of the model's residuals r at (shift, sigma) (the linear levels projected out, as
// in the fit), with the residual variance over bins - params degrees of
// freedom; 0 when it cannot be formed. Evaluates the model again: read its
// levels before.
double growth_sd(Model& model, double shift, double sigma, const Eigen::VectorXd& r, int params) {
  const auto n = static_cast<double>(model.bins.size());
  if (!(n > params + 1)) return 0;
  constexpr double h = 1e-4;
  Eigen::VectorXd r1, r2;
  if (!model.eval(shift + h, sigma, r1) || !model.eval(shift, sigma + h, r2)) return 0;
  Eigen::MatrixXd J(r.size(), 2);
  J.col(0) = (r1 - r) / h;
  J.col(1) = (r2 - r) / h;
  const Eigen::Matrix2d H = J.transpose() * J;
  const double s2 = r.squaredNorm() / (n - params);
  const Eigen::Vector2d grad(1.0, model.limb ? sigma / model.rho : 0.0);
  const Eigen::LDLT<Eigen::Matrix2d> ldlt(H);
  if (ldlt.info() != Eigen::Success) return 0;
  const double var = s2 * grad.dot(ldlt.solve(grad));
  return std::isfinite(var) && var > 0 ? std::sqrt(var) : 0;
}

// Pools the pixels with signed distance d in (-reach_in, reach_out) to the
// ellipse into 0.1 px bins, each summarised by its `trim`-trimmed mean.
// for_each_pixel(add) calls add(pixel, its undistorted position) for each.
// decide_trim > 0: also the look test (ProfileFit::limb_z, weight), on bins
// summarised with that trim from the same pooled pixels.
// censor: bins where more than `trim` of the pixels are clipped (0 or 255)
// are left out; in the others the trimmed mean does not see the clipped tail.
template <class ForEachPixel>
ProfileFit fit_profile(const cv::Mat& gray, cv::Point origin, const Ellipse& e, double reach_in, double reach_out,
                       double trim, double decide_trim, bool censor, ProfileScratch& scratch,
                       ForEachPixel&& for_each_pixel) {
  ProfileFit out;
  if (e.a <= 0 || e.b <= 0) return out;
  constexpr double kBin = 0.1;
  const int nbins = std::max(1, static_cast<int>(std::ceil((reach_in + reach_out) / kBin)));
  std::vector<Bin>& acc = scratch.acc;
  std::vector<std::vector<std::uint8_t>>& values = scratch.values;
  std::vector<std::vector<std::uint8_t>>& dirs = scratch.dirs;
  acc.assign(static_cast<std::size_t>(nbins), Bin{});
  values.resize(static_cast<std::size_t>(nbins));
  for (auto& v : values) v.clear();
  const bool screen = reach_in >= kScreenMinReach;
  if (screen) {
    dirs.resize(static_cast<std::size_t>(nbins));
    for (auto& v : dirs) v.clear();
  }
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
    if (screen)
      dirs[k].push_back(
          static_cast<std::uint8_t>(direction_index(undistorted.x - e.cx, undistorted.y - e.cy, kScreenDirs)));
    ++out.samples;
  });
  if (screen) out.screened_dirs = screen_directions(acc, scratch, reach_in);
  // A bin is a profile sample only if most of the circumference contributes
  // to it: where the band bulges (a dust speck notches the threshold contour)
  // a bin at the band's reach would hold only the speck's surroundings, and a
  // dark patch there reads as limb darkening.
  std::vector<double>& counts = scratch.counts;
  counts.clear();
  for (const Bin& b : acc)
    if (b.w > 0) counts.push_back(b.w);
  double min_w = 4;
  if (!counts.empty()) {
    const auto mid = counts.begin() + static_cast<std::ptrdiff_t>(counts.size() / 2);
    std::nth_element(counts.begin(), mid, counts.end());
    min_w = std::max(min_w, 0.25 * *mid);
  }
  for (std::size_t k = 0; k < acc.size(); ++k) {
    std::size_t clipped = 0, white = 0;
    for (const std::uint8_t v : values[k]) {
      clipped += v == 0 || v == 255;
      white += v == 255;
    }
    const double share = trim * static_cast<double>(values[k].size());
    out.white_bins += acc[k].w >= min_w && static_cast<double>(white) > share;
    if (censor && static_cast<double>(clipped) > share) acc[k].w = 0;
  }
  std::vector<Bin>& bins = scratch.bins;
  bins.clear();
  for (std::size_t k = 0; k < acc.size(); ++k)
    if (acc[k].w >= min_w)
      bins.push_back({acc[k].d / acc[k].w, trimmed_mean(values[k], trim), acc[k].w, std::sqrt(acc[k].w)});
  if (bins.size() < static_cast<std::size_t>(nbins / (censor ? 6 : 3))) return out;

  Model model{bins, 0.5 * (e.a + e.b), Eigen::Vector3d::Zero(), true, {}};
  double shift = 0, sigma = 1.0;
  Eigen::VectorXd r;
  if (!fit_shift_sigma(model, shift, sigma, r)) return out;
  double wsum = 0;
  for (const Bin& b : bins) wsum += b.w;
  out.ok = std::abs(shift) < 1.5 && sigma > 0.3 && sigma < kMaxSigma;
  out.shift_px = shift;
  out.sigma_px = sigma;
  out.background = model.lin(0);
  out.step = model.lin(1);
  out.ramp = model.lin(2);
  out.rms = std::sqrt(r.squaredNorm() / wsum);
  out.bins = static_cast<int>(bins.size());
  if (out.ok) out.grow_sd_px = growth_sd(model, shift, sigma, r, 5);
  if (!(decide_trim > 0)) return out;
  // The look test: the plain blurred step fitted to the same bins (its own
  // shift and width, from the limb fit's and from the start) against the limb
  // model, by the F statistic of the one extra parameter. Its bins may be
  // trimmed harder than the shift's: a test must not be moved by what covers
  // part of the circumference (a highlight reaching toward the limb, a speck),
  // where the shift wants the efficiency of a light trim.
  std::vector<Bin>& tbins = scratch.test_bins;
  if (decide_trim != trim) {
    tbins.clear();
    for (std::size_t k = 0; k < acc.size(); ++k)
      if (acc[k].w >= min_w)
        tbins.push_back({acc[k].d / acc[k].w, trimmed_mean(values[k], decide_trim), acc[k].w, std::sqrt(acc[k].w)});
  }
  const std::vector<Bin>& test = decide_trim != trim ? tbins : bins;
  Model limb_model{test, model.rho, Eigen::Vector3d::Zero(), true, {}};
  Model step_model{test, model.rho, Eigen::Vector3d::Zero(), false, {}};
  double sh1 = shift, sg1 = sigma;
  Eigen::VectorXd r1;
  double rss1 = r.squaredNorm();
  ProfileFit t = out;  // the test fit's photometry
  if (decide_trim != trim) {
    if (!fit_shift_sigma(limb_model, sh1, sg1, r1)) return out;
    rss1 = r1.squaredNorm();
    t.step = limb_model.lin(1);
    t.ramp = limb_model.lin(2);
  }
  double rss0 = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_r0;
  for (const auto& [s0, g0] : {std::pair{sh1, sg1}, std::pair{0.0, 1.0}}) {
    double sh = s0, sg = g0;
    Eigen::VectorXd r0;
    if (fit_shift_sigma(step_model, sh, sg, r0) && r0.squaredNorm() < rss0) {
      rss0 = r0.squaredNorm();
      out.step_shift_px = sh;
      out.step_sigma_px = sg;
      out.step_level_out = step_model.lin(0);
      out.step_level_in = step_model.lin(0) + step_model.lin(1);
      best_r0 = std::move(r0);
    }
  }
  out.step_ok = std::isfinite(rss0) && std::abs(out.step_shift_px) < 1.5 && out.step_sigma_px > 0.3 &&
                out.step_sigma_px < kMaxSigma;
  if (out.step_ok) out.step_grow_sd_px = growth_sd(step_model, out.step_shift_px, out.step_sigma_px, best_r0, 4);
  const double dof = std::max(1.0, static_cast<double>(test.size()) - 5);
  if (std::isfinite(rss0) && rss1 > 0) t.limb_z = std::sqrt(std::max(0.0, (rss0 - rss1) / (rss1 / dof)));
  out.limb_z = t.limb_z;
  out.weight = shaded_weight(t, model.rho);
  return out;
}

}  // namespace

ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, std::span<const cv::Point> band,
                                  const Ellipse& e, const UndistortTable& undistort) {
  ProfileScratch scratch;
  return fit_silhouette_profile(gray, origin, band, e, undistort, scratch);
}

ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, cv::Rect region, const Ellipse& e,
                                  const UndistortTable& undistort, double reach_in_px, double reach_out_px) {
  ProfileScratch scratch;
  return fit_silhouette_profile(gray, origin, region, e, undistort, reach_in_px, reach_out_px, scratch);
}

ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, std::span<const cv::Point> band,
                                  const Ellipse& e, const UndistortTable& undistort, ProfileScratch& scratch) {
  // Interquartile: where a speck notches the contour the band bulges inward,
  // so the bins at the band's depth can be a fifth speck.
  return fit_profile(gray, origin, e, 4.5, 4.5, 0.25, 0.25, false, scratch, [&](auto&& add) {
    for (const cv::Point& p : band) add(p, undistort(p.x, p.y));
  });
}

ProfileFit fit_silhouette_profile(const cv::Mat& gray, cv::Point origin, cv::Rect region, const Ellipse& e,
                                  const UndistortTable& undistort, double reach_in_px, double reach_out_px,
                                  ProfileScratch& scratch, bool decide_look, bool censor,
                                  std::span<const std::uint8_t> skip_dirs) {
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
  const std::size_t n_dirs = skip_dirs.size();
  // Every region pixel in reach enters, so a speck is the same small share of
  // every bin it touches: 10 % trimming suffices, and the size on shaded
  // spheres is noise-limited, so the efficiency counts (sd -4 % at 600 mm).
  return fit_profile(
      gray, origin, e, reach_in_px, reach_out_px, 0.10, decide_look ? 0.25 : 0.0, censor, scratch, [&](auto&& add) {
        std::array<cv::Point2d, 64> row;  // undistortion tables have steps of at most 64 px
        for (int by = std::max(0, region.y) / kBlock * kBlock; by < y_end; by += kBlock) {
          const int y0 = std::max(by, region.y), ye = std::min(by + kBlock, y_end);
          for (int bx = std::max(0, region.x) / kBlock * kBlock; bx < x_end; bx += kBlock) {
            const int x0 = std::max(bx, region.x), xe = std::min(bx + kBlock, x_end);
            if (x0 >= xe || far_from_ring(0.5 * (x0 + xe - 1), 0.5 * (y0 + ye - 1))) continue;
            for (int y = y0; y < ye; ++y) {
              undistort.row_in_cell(x0, y, xe - x0, row.data());
              for (int x = x0; x < xe; ++x) {
                const cv::Point2d& q = row[static_cast<std::size_t>(x - x0)];
                if (!skip_dirs.empty()) {
                  const double t = std::atan2(q.y - e.cy, q.x - e.cx);
                  const auto k = std::min(
                      static_cast<std::size_t>((t + M_PI) / (2 * M_PI) * static_cast<double>(n_dirs)), n_dirs - 1);
                  if (skip_dirs[k]) continue;
                }
                add(cv::Point(x, y), q);
              }
            }
          }
        }
      });
}

void warm_up_profile_tables() {
  profile_table();
  disc_step_table();
}

bool ProfileFit::shaded() const { return ok && weight >= 0.5; }

Ellipse apply_profile_shift(const Ellipse& e, const ProfileFit& f) { return apply_profile_shift(e, f, f.weight); }

Ellipse apply_step_shift(const Ellipse& e, const ProfileFit& f) {
  if (!f.step_ok) return e;
  const double grow = f.step_shift_px;  // the disc step's blur bias is in its model
  Ellipse out = e;
  out.a += grow;
  out.b += grow;
  return out;
}

Ellipse apply_profile_shift(const Ellipse& e, const ProfileFit& f, double weight) {
  if (!f.ok || !(weight > 0)) return e;
  const double grow = std::min(weight, 1.0) * f.limb_growth_px(0.5 * (e.a + e.b));
  Ellipse out = e;
  out.a += grow;
  out.b += grow;
  return out;
}

}  // namespace sphered
