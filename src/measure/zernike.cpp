#include "measure/zernike.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <tuple>

namespace sphered::zernike {

const char* to_string(Operator op) { return enum_name(kOperatorNames, op); }

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kMoments = 7;  // Z00, Re Z11, Im Z11, Z20, Re Z31, Im Z31, Z40
constexpr int kLanes = 8;    // packed stride (one padding lane keeps the loop 8-wide)

// ---------------------------------------------------------------------------
// Quadrature

struct GaussLegendre {
  std::vector<double> x, w;  // nodes and weights on [-1, 1]
};

GaussLegendre gauss_legendre(int n) {
  GaussLegendre g;
  g.x.resize(static_cast<std::size_t>(n));
  g.w.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    double z = std::cos(std::numbers::pi * (i + 0.75) / (n + 0.5));
    double dp = 0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = z;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1) * z * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (z * p1 - p0) / (z * z - 1);
      const double dz = p1 / dp;
      z -= dz;
      if (std::abs(dz) < 1e-15) break;
    }
    g.x[static_cast<std::size_t>(i)] = z;
    g.w[static_cast<std::size_t>(i)] = 2 / ((1 - z * z) * dp * dp);
  }
  return g;
}

// ---------------------------------------------------------------------------
// Masks: integral over (pixel ∩ unit disk) of the conjugate polynomials.
// For fixed x the y-integral is a polynomial (antiderivatives below); the x
// integral is split where the disk boundary crosses the pixel's top/bottom
// edge and done in theta (x = sin theta) so the sqrt at x = ±1 is smooth.

void y_antiderivative(double x, double y, double out[kMoments]) {
  const double x2 = x * x, y2 = y * y, y3 = y2 * y;
  out[0] = y;
  out[1] = x * y;
  out[2] = -0.5 * y2;
  out[3] = (2 * x2 - 1) * y + (2.0 / 3.0) * y3;
  out[4] = x * ((3 * x2 - 2) * y + y3);
  out[5] = -((3 * x2 - 2) * 0.5 * y2 + 0.75 * y2 * y2);
  out[6] = (6 * x2 * x2 - 6 * x2 + 1) * y + (4 * x2 - 2) * y3 + 1.2 * y3 * y2;
}

void integrate_pixel(double x0, double x1, double y0, double y1, const GaussLegendre& gl, double out[kMoments]) {
  std::fill(out, out + kMoments, 0.0);
  const double a = std::max(x0, -1.0), b = std::min(x1, 1.0);
  if (a >= b) return;
  std::array<double, 6> br{};
  int nb = 0;
  br[nb++] = a;
  br[nb++] = b;
  for (double yy : {y0, y1}) {
    if (std::abs(yy) >= 1) continue;
    const double xb = std::sqrt(1 - yy * yy);
    for (double c : {-xb, xb})
      if (c > a && c < b) br[nb++] = c;
  }
  // Insertion sort of at most 6 values (std::sort trips a false -Warray-bounds here).
  for (int i = 1; i < nb; ++i)
    for (int j = i; j > 0 && br[static_cast<std::size_t>(j)] < br[static_cast<std::size_t>(j - 1)]; --j)
      std::swap(br[static_cast<std::size_t>(j)], br[static_cast<std::size_t>(j - 1)]);
  double hi[kMoments], lo[kMoments];
  for (int s = 0; s + 1 < nb; ++s) {
    const double ta = std::asin(br[s]), tb = std::asin(br[s + 1]);
    if (tb <= ta) continue;
    const double half = 0.5 * (tb - ta), mid = 0.5 * (tb + ta);
    for (std::size_t q = 0; q < gl.x.size(); ++q) {
      const double t = mid + half * gl.x[q];
      const double x = std::sin(t), h = std::cos(t);
      const double ylo = std::max(y0, -h), yhi = std::min(y1, h);
      if (yhi <= ylo) continue;
      y_antiderivative(x, yhi, hi);
      y_antiderivative(x, ylo, lo);
      const double wq = gl.w[q] * half * h;  // dx = cos(theta) dtheta
      for (int m = 0; m < kMoments; ++m) out[m] += wq * (hi[m] - lo[m]);
    }
  }
}

std::vector<float> pack(const MaskSet& m) {
  const int n = m.N;
  std::vector<float> p(static_cast<std::size_t>(n * n * kLanes), 0.0f);
  const cv::Mat* mats[kMoments] = {&m.M00, &m.M11re, &m.M11im, &m.M20, &m.M31re, &m.M31im, &m.M40};
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < kMoments; ++k)
        p[static_cast<std::size_t>((i * n + j) * kLanes + k)] = static_cast<float>(mats[k]->at<double>(i, j));
  return p;
}

// ---------------------------------------------------------------------------
// Blurred, curved step model in unit-disk units (edge at distance u from the
// window centre along the normal, bright side beyond it, step height 1).
//   A_m(u): step moments  A11 = 2/3 h^3, A20 = 2/3 u h^3, A31 = 2/15 h^3 (6u^2-1),
//           A40 = 2/15 u h^3 (8u^2-3), h = sqrt(1-u^2)  (docs/method.md section 5).
//   C_m(u): first-order curvature term. The bright region {x > u + c y^2/2}
//           loses the strip between the tangent line and the parabola, so
//           dZ_m = -c C_m(u), C_m(u) = 1/2 ∫ y^2 V_m(u, y) dy over the chord.
// Gaussian blur (std s across the edge) convolves both in u; blurring a curved
// edge also moves it by c s^2/2 (tangential shifts of a circle move its nearest
// point away), so the model moments are
//   Z_m = k [ B_m(u, s) + c E_m(u, s) ],  B_m = E_t A_m(u+t),
//   E_m = s^2/2 dB_m/du - E_t C_m(u+t).
// Tables over (u, s) are universal (independent of N); a window of N px maps
// pixel offsets d and widths sigma as u = d/(N/2), s = sigma/(N/2).

void step_terms(double u, double a[4], double c[4]) {
  if (u <= -1 || u >= 1) {
    std::fill(a, a + 4, 0.0);
    std::fill(c, c + 4, 0.0);
    return;
  }
  const double u2 = u * u, h2 = 1 - u2, h = std::sqrt(h2), h3 = h2 * h, h5 = h3 * h2, h7 = h5 * h2;
  a[0] = 2.0 / 3.0 * h3;
  a[1] = 2.0 / 3.0 * u * h3;
  a[2] = 2.0 / 15.0 * h3 * (6 * u2 - 1);
  a[3] = 2.0 / 15.0 * u * h3 * (8 * u2 - 3);
  c[0] = u * h3 / 3;
  c[1] = (2 * u2 - 1) * h3 / 3 + 0.4 * h5;
  c[2] = u * ((3 * u2 - 2) * h3 / 3 + 0.6 * h5);
  c[3] = (6 * u2 * u2 - 6 * u2 + 1) * h3 / 3 + (12 * u2 - 6) * h5 / 5 + 6 * h7 / 7;
}

class ModelTable {
 public:
  static constexpr int NU = 360;  // u nodes at -0.9 + (i + 1/2) * DU (symmetric, none at 0)
  static constexpr double U0 = -0.9, DU = 0.005;
  static constexpr int NS = 81;  // s nodes at j * DS
  static constexpr double DS = 0.01;
  static constexpr int NF = 6;  // B11, B20, B31, E11, E20, E31
  static constexpr double s_max() { return (NS - 1) * DS; }
  static double u_node(int i) { return U0 + (i + 0.5) * DU; }

  static const ModelTable& get() {
    static const ModelTable t;
    return t;
  }
  // Row of NU values of function f at width node is.
  const double* row(int f, int is) const { return &v_[(static_cast<std::size_t>(f) * NS + is) * NU]; }

 private:
  ModelTable() : v_(static_cast<std::size_t>(NF) * NS * NU) {
    const GaussLegendre gl = gauss_legendre(48);
    double a[4], c[4];
    constexpr int kM[3] = {0, 1, 2};  // A11, A20, A31 of step_terms
    for (int iu = 0; iu < NU; ++iu) {
      const double u = u_node(iu);
      step_terms(u, a, c);
      for (int m : kM) {
        set(m, 0, iu, a[m]);
        set(3 + m, 0, iu, -c[m]);
      }
      for (int is = 1; is < NS; ++is) {
        const double s = is * DS;
        const double lo = std::max(-1.0, u - 8 * s), hi = std::min(1.0, u + 8 * s);
        const double ta = std::asin(lo), tb = std::asin(hi);
        const double half = 0.5 * (tb - ta), mid = 0.5 * (tb + ta);
        const double norm = 1 / (s * std::sqrt(2 * std::numbers::pi));
        double b[3] = {0, 0, 0}, e[3] = {0, 0, 0};
        for (std::size_t q = 0; q < gl.x.size(); ++q) {
          const double t = mid + half * gl.x[q];
          const double x = std::sin(t);
          const double dx = x - u;
          const double w = gl.w[q] * half * std::cos(t) * norm * std::exp(-0.5 * dx * dx / (s * s));
          step_terms(x, a, c);
          for (int m : kM) {
            b[m] += w * a[m];
            e[m] += w * (0.5 * dx * a[m] - c[m]);
          }
        }
        for (int m : kM) {
          set(m, is, iu, b[m]);
          set(3 + m, is, iu, e[m]);
        }
      }
    }
  }
  void set(int f, int is, int iu, double x) { v_[(static_cast<std::size_t>(f) * NS + is) * NU + iu] = x; }
  std::vector<double> v_;
};

// The model at one width for one window, as ratio curves over the u nodes:
// R = Z20/Z'11 (odd, monotone), Q = Z'31/Z'11 (even; Gao's Z31 estimate),
// K = Z'11/k; d* are the first-order curvature slopes.
struct Slice {
  using Curve = std::array<double, ModelTable::NU>;
  double s = 0;              // width in unit-disk units
  double inv_slope0 = 1;     // 1 / R'(0), for the inversion's first guess
  double q_guess_scale = 0;  // d(u^2)/dQ over the range, for invert_Q's first guess
  Curve R{}, dR{}, Q{}, dQ{}, K{}, dK{};
  // Node range [lo, hi] that is built and searched: |u| up to the largest
  // offset a candidate can be accepted with (set_range), not the whole table;
  // the builds are the width iteration's main cost.
  int lo = 0, hi = ModelTable::NU - 1;

  void set_range(double u_max) {
    constexpr int c = ModelTable::NU / 2;
    const int half = std::clamp(static_cast<int>(std::ceil(u_max / ModelTable::DU)) + 2, 2, c);
    lo = c - half;
    hi = c + half - 1;
  }

  // with_q: also Q and K (the final pass); the width iterations need only R.
  void build(double s_unit, bool with_q = true) {
    const ModelTable& t = ModelTable::get();
    s = std::clamp(s_unit, 0.0, ModelTable::s_max());
    // Cubic Lagrange in s over 4 nodes (the table is smooth in s).
    const double fs = s / ModelTable::DS;
    const int j0 = std::clamp(static_cast<int>(std::floor(fs)) - 1, 0, ModelTable::NS - 4);
    const double x = fs - j0;
    double w[4];
    for (int a = 0; a < 4; ++a) {
      double p = 1;
      for (int b = 0; b < 4; ++b)
        if (b != a) p *= (x - b) / (a - b);
      w[a] = p;
    }
    auto blend = [&](int f, Curve& outc) {
      const double *r0 = t.row(f, j0), *r1 = t.row(f, j0 + 1), *r2 = t.row(f, j0 + 2), *r3 = t.row(f, j0 + 3);
      for (int i = lo; i <= hi; ++i) outc[i] = w[0] * r0[i] + w[1] * r1[i] + w[2] * r2[i] + w[3] * r3[i];
    };
    Curve& b11 = K;
    Curve& e11 = dK;
    blend(0, b11);
    blend(1, R);
    blend(3, e11);
    blend(4, dR);
    if (with_q) {
      blend(2, Q);
      blend(5, dQ);
    }
    for (int i = lo; i <= hi; ++i) {
      const double inv = 1 / b11[i];
      R[i] *= inv;
      dR[i] = (dR[i] - R[i] * e11[i]) * inv;
      if (with_q) {
        Q[i] *= inv;
        dQ[i] = (dQ[i] - Q[i] * e11[i]) * inv;
      }
    }
    constexpr std::size_t c = ModelTable::NU / 2;
    inv_slope0 = ModelTable::DU / (R[c] - R[c - 1]);
    if (with_q) {
      const double uh = ModelTable::u_node(hi), ua0 = ModelTable::u_node(static_cast<int>(c));
      q_guess_scale = (uh * uh - ua0 * ua0) / (Q[static_cast<std::size_t>(hi)] - Q[c]);
    }
  }

  // (u - U0) / DU - 1/2 >= 0 inside the table, so truncation is floor there.
  static constexpr double kInvDU = 1 / ModelTable::DU;
  double lerp_at(const Curve& a, double u) const {
    const double fi = (u - ModelTable::U0) * kInvDU - 0.5;
    const int i = std::clamp(static_cast<int>(fi), lo, hi - 1);
    const double t = fi - i;
    return a[static_cast<std::size_t>(i)] * (1 - t) + a[static_cast<std::size_t>(i) + 1] * t;
  }

  // R is monotone increasing: u with R(u) = y, NaN outside the table. Starts at
  // the linear guess and walks (R is close to linear, so 0-3 steps). *du_dr
  // receives the local inverse slope.
  double invert_R(double y, double* du_dr = nullptr) const {
    if (!(y >= R[lo] && y <= R[hi])) return kNaN;
    const double guess = y * inv_slope0;
    int i = std::clamp(static_cast<int>((guess - ModelTable::U0) * kInvDU - 0.5), lo, hi - 1);
    while (i > lo && R[static_cast<std::size_t>(i)] > y) --i;
    while (i < hi - 1 && R[static_cast<std::size_t>(i) + 1] < y) ++i;
    const double f0 = R[static_cast<std::size_t>(i)], f1 = R[static_cast<std::size_t>(i) + 1];
    if (!(f1 > f0)) return kNaN;
    if (du_dr) *du_dr = ModelTable::DU / (f1 - f0);
    return ModelTable::u_node(i) + (y - f0) / (f1 - f0) * ModelTable::DU;
  }

  // Q is even and increasing for u >= 0: |u| with Q(|u|) = y, interpolated in
  // u^2 (Q is close to linear in u^2). NaN above the table.
  double invert_Q(double y) const {
    constexpr int i0 = ModelTable::NU / 2;
    if (!(y <= Q[hi])) return kNaN;
    // First guess from Q linear in u^2 between the centre and the range end,
    // then walk to the bracketing pair (0-2 steps).
    const double ua0 = ModelTable::u_node(i0);
    const double g2 = ua0 * ua0 + std::max(0.0, y - Q[i0]) * q_guess_scale;
    int i = std::clamp(static_cast<int>((std::sqrt(g2) - ModelTable::U0) * kInvDU - 0.5), i0, hi - 1);
    while (i > i0 && Q[static_cast<std::size_t>(i)] > y) --i;
    while (i < hi - 1 && Q[static_cast<std::size_t>(i) + 1] <= y) ++i;
    const double ua = ModelTable::u_node(i), ub = ModelTable::u_node(i + 1);
    const double f0 = Q[static_cast<std::size_t>(i)], f1 = Q[static_cast<std::size_t>(i) + 1];
    if (!(f1 > f0)) return kNaN;
    const double u2 = ua * ua + (y - f0) / (f1 - f0) * (ub * ub - ua * ua);
    return u2 > 0 ? std::sqrt(u2) : 0.0;
  }

  // Distance estimates, curvature c in unit-disk units (one first-order step).
  // Curvature moves R by c dR(u) to first order; undone through the local slope.
  double u_from_R(double r, double c) const {
    double du_dr = 0;
    const double u = invert_R(r, &du_dr);
    if (c == 0 || !std::isfinite(u)) return u;
    return u - c * lerp_at(dR, u) * du_dr;
  }
  double absu_from_Q(double q, double c, double u_hint) const {
    if (c != 0 && std::isfinite(u_hint)) q -= c * lerp_at(dQ, u_hint);
    return invert_Q(q);
  }
  double k_unit(double u, double c) const { return lerp_at(K, u) + c * lerp_at(dK, u); }
  double q_model(double u, double c) const { return lerp_at(Q, u) + c * lerp_at(dQ, u); }
};

// ---------------------------------------------------------------------------
// Hot loop helpers.

// Correlate a packed mask set (n x n) with the n x n window centred on p,
// reading the image rows directly: per pixel one broadcast times the 8-float
// mask vector (GCC/Clang vector extensions). This is the hot loop of the whole
// pipeline. On x86-64 CPUs with AVX2 and FMA (checked once at run time) it is
// one ymm FMA per pixel; elsewhere two 4-float multiply-adds (SSE/NEON), so the
// baseline build runs on any CPU. Both sum in float; FMA rounds once where the
// baseline rounds twice, so they differ at float rounding (the accuracy tests
// run both, SPHERED_DISABLE_AVX2 below).
using f32x4 = float __attribute__((vector_size(16)));
using f32x8 = float __attribute__((vector_size(32)));

template <int N>
[[gnu::always_inline]] inline void correlate_u8_base(const std::uint8_t* top_left, std::size_t step,
                                                     const float* packed, double z[kMoments]) {
  // One accumulator per row: N independent chains of N multiply-adds instead of
  // one chain of N^2 (the loop is latency-bound otherwise).
  f32x4 a0[N], a1[N];
  for (int i = 0; i < N; ++i) {
    const std::uint8_t* row = top_left + static_cast<std::size_t>(i) * step;
    const float* m = packed + i * N * kLanes;
    a0[i] = f32x4{0, 0, 0, 0};
    a1[i] = f32x4{0, 0, 0, 0};
    for (int j = 0; j < N; ++j) {
      f32x4 m0, m1;
      std::memcpy(&m0, m + j * kLanes, sizeof m0);
      std::memcpy(&m1, m + j * kLanes + 4, sizeof m1);
      const float v = static_cast<float>(row[j]);
      a0[i] += v * m0;
      a1[i] += v * m1;
    }
  }
  for (int i = 1; i < N; ++i) {
    a0[0] += a0[i];
    a1[0] += a1[i];
  }
  for (int k = 0; k < 4; ++k) z[k] = a0[0][k];
  for (int k = 0; k < 3; ++k) z[4 + k] = a1[0][k];
}

#if defined(__x86_64__) && defined(__GNUC__)
#define SPHERED_HAVE_AVX2_PATH 1
template <int N>
[[gnu::always_inline]] inline void correlate_u8_wide(const std::uint8_t* top_left, std::size_t step,
                                                     const float* packed, double z[kMoments]) {
  f32x8 a[N];  // one accumulator per row, as above
  for (int i = 0; i < N; ++i) {
    const std::uint8_t* row = top_left + static_cast<std::size_t>(i) * step;
    const float* m = packed + i * N * kLanes;
    a[i] = f32x8{0, 0, 0, 0, 0, 0, 0, 0};
    for (int j = 0; j < N; ++j) {
      f32x8 mv;
      std::memcpy(&mv, m + j * kLanes, sizeof mv);
      a[i] += static_cast<float>(row[j]) * mv;
    }
  }
  for (int i = 1; i < N; ++i) a[0] += a[i];
  for (int k = 0; k < kMoments; ++k) z[k] = a[0][k];
}
template <int N>
[[gnu::target("avx2,fma")]] void correlate_u8_avx2(const std::uint8_t* tl, std::size_t step, const float* p,
                                                   double z[kMoments]) {
  correlate_u8_wide<N>(tl, step, p, z);
}
// SPHERED_DISABLE_AVX2=1 forces the baseline loop (the tests run both).
const bool kHaveAvx2 =
    __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && std::getenv("SPHERED_DISABLE_AVX2") == nullptr;
#endif

template <int N>
void correlate_u8(const std::uint8_t* tl, std::size_t step, const float* p, double z[kMoments]) {
#ifdef SPHERED_HAVE_AVX2_PATH
  if (kHaveAvx2) return correlate_u8_avx2<N>(tl, step, p, z);
#endif
  correlate_u8_base<N>(tl, step, p, z);
}

}  // namespace

const char* moment_loop() {
#ifdef SPHERED_HAVE_AVX2_PATH
  if (kHaveAvx2) return "avx2+fma";
#endif
  return "portable";
}

namespace {

template <typename T>
void correlate_at(const cv::Mat& img, cv::Point p, const float* packed, int n, double z[kMoments]) {
  f32x4 a0 = {0, 0, 0, 0}, a1 = {0, 0, 0, 0};
  const int r = n / 2;
  for (int i = 0; i < n; ++i) {
    const T* row = img.ptr<T>(p.y - r + i) + (p.x - r);
    const float* m = packed + i * n * kLanes;
    for (int j = 0; j < n; ++j) {
      f32x4 m0, m1;
      std::memcpy(&m0, m + j * kLanes, sizeof m0);
      std::memcpy(&m1, m + j * kLanes + 4, sizeof m1);
      const float v = static_cast<float>(row[j]);
      a0 += v * m0;
      a1 += v * m1;
    }
  }
  for (int k = 0; k < 4; ++k) z[k] = a0[k];
  for (int k = 0; k < 3; ++k) z[4 + k] = a1[k];
}

void correlate(const cv::Mat& img, cv::Point p, const float* packed, int n, double z[kMoments]) {
  const int r = n / 2;
  switch (img.type()) {
    case CV_8UC1: {
      const std::uint8_t* tl = img.ptr<std::uint8_t>(p.y - r) + (p.x - r);
      const std::size_t st = img.step[0];
      switch (n) {
        case 7: correlate_u8<7>(tl, st, packed, z); break;
        case 9: correlate_u8<9>(tl, st, packed, z); break;
        // The wider pairs of the defocus levels (EdgeDetector::kWindowLevels).
        case 11: correlate_u8<11>(tl, st, packed, z); break;
        case 13: correlate_u8<13>(tl, st, packed, z); break;
        case 15: correlate_u8<15>(tl, st, packed, z); break;
        case 17: correlate_u8<17>(tl, st, packed, z); break;
        case 19: correlate_u8<19>(tl, st, packed, z); break;
        case 21: correlate_u8<21>(tl, st, packed, z); break;
        default: correlate_at<std::uint8_t>(img, p, packed, n, z); break;
      }
      break;
    }
    case CV_16UC1: correlate_at<std::uint16_t>(img, p, packed, n, z); break;
    default: correlate_at<float>(img, p, packed, n, z); break;
  }
}

bool window_fits(const cv::Mat& img, cv::Point p, int r) {
  return p.x - r >= 0 && p.y - r >= 0 && p.x + r < img.cols && p.y + r < img.rows;
}

// Rotated moments of one window.
struct WindowMoments {
  double z11 = 0;                    // |Z11| = Z'11
  double z20 = 0, z31 = 0, z40 = 0;  // Z20, Z'31 (real after rotation), Z40
  double nx = 0, ny = 0;             // unit normal, dark -> bright, image axes
  bool valid = false;
};

WindowMoments rotate(const double z[kMoments]) {
  WindowMoments w;
  // Z11 = sum I (x - i y): its real part grows toward +x and its imaginary part
  // toward -y, so the dark-to-bright direction in image axes is (Re, -Im).
  const double re = z[1], im = z[2];
  const double mag = std::sqrt(re * re + im * im);
  if (!(mag > 0)) return w;
  w.z11 = mag;
  w.nx = re / mag;
  w.ny = -im / mag;
  w.z20 = z[3];
  // Z'31 = Z31 e^{-i phi} with phi = arg Z11, i.e. Re(Z31 conj(Z11)) / |Z11|.
  w.z31 = (z[4] * re + z[5] * im) / mag;
  w.z40 = z[6];
  w.valid = true;
  return w;
}

struct Record {
  cv::Point p;
  WindowMoments m7;  // the classic window for Operator::classic
  WindowMoments m9;
  double ax = 0, ay = 0;  // approximate position (step model) for the curvature estimate
  double curv = 0;        // 1/px
};

struct CellSums {
  double n = 0, px = 0, py = 0, nx = 0, ny = 0;
  double pxpx = 0, pxpy = 0, pypy = 0, pxnx = 0, pxny = 0, pynx = 0, pyny = 0;
  CellSums& operator+=(const CellSums& o) {
    n += o.n, px += o.px, py += o.py, nx += o.nx, ny += o.ny;
    pxpx += o.pxpx, pxpy += o.pxpy, pypy += o.pypy;
    pxnx += o.pxnx, pxny += o.pxny, pynx += o.pynx, pyny += o.pyny;
    return *this;
  }
};

struct Final {
  EdgePoint e;
  double d13 = 0;  // |l1 - l3|, px
  double dk = 0;   // |k1 - k2| / (k1 + k2)
};

struct Scratch {
  std::vector<Record> recs;
  std::vector<Final> finals;
  std::vector<CellSums> cells;
  std::vector<double> work, work2, work3, work4;
  Slice slice_a, slice_b, slice_c, slice_d, slice_q;
};

}  // namespace

// The caller-owned scratch of detect() (zernike.hpp) is this file's Scratch.
struct EdgeScratch::Impl : Scratch {};

namespace {

// Signed local curvature from the normals: along the edge dn/ds = -c t. Per
// 8 x 8 px cell the sums of P, n, P n^T and P P^T are accumulated; over the
// 3 x 3 block of cells around each point, with t the tangent of the mean
// normal and s = (P - mean P) . t the arc coordinate, the regression of n . t
// on s gives c = -cov(s, n.t) / var(s). O(points + cells).
void estimate_curvature(std::vector<Record>& recs, Scratch& sc) {
  constexpr double kCell = 8.0;
  double x0 = recs[0].ax, y0 = recs[0].ay, x1 = x0, y1 = y0;
  for (const Record& r : recs) {
    x0 = std::min(x0, r.ax);
    x1 = std::max(x1, r.ax);
    y0 = std::min(y0, r.ay);
    y1 = std::max(y1, r.ay);
  }
  const int gw = static_cast<int>((x1 - x0) / kCell) + 1, gh = static_cast<int>((y1 - y0) / kCell) + 1;
  auto cell_xy = [&](const Record& r) {
    return std::pair{static_cast<int>((r.ax - x0) / kCell), static_cast<int>((r.ay - y0) / kCell)};
  };
  std::vector<CellSums>& cells = sc.cells;
  cells.assign(static_cast<std::size_t>(gw * gh), CellSums{});
  for (const Record& r : recs) {
    const auto [cx, cy] = cell_xy(r);
    CellSums& c = cells[static_cast<std::size_t>(cy * gw + cx)];
    // Positions relative to the grid origin keep the sums well conditioned.
    const double px = r.ax - x0, py = r.ay - y0;
    c.n += 1;
    c.px += px;
    c.py += py;
    c.nx += r.m7.nx;
    c.ny += r.m7.ny;
    c.pxpx += px * px;
    c.pxpy += px * py;
    c.pypy += py * py;
    c.pxnx += px * r.m7.nx;
    c.pxny += px * r.m7.ny;
    c.pynx += py * r.m7.nx;
    c.pyny += py * r.m7.ny;
  }
  std::vector<double>& curv = sc.work;
  curv.assign(cells.size(), kNaN);
  for (int cy = 0; cy < gh; ++cy)
    for (int cx = 0; cx < gw; ++cx) {
      if (cells[static_cast<std::size_t>(cy * gw + cx)].n == 0) continue;
      CellSums a;
      for (int yy = std::max(0, cy - 1); yy <= std::min(gh - 1, cy + 1); ++yy)
        for (int xx = std::max(0, cx - 1); xx <= std::min(gw - 1, cx + 1); ++xx)
          a += cells[static_cast<std::size_t>(yy * gw + xx)];
      if (a.n < 6) continue;
      const double inv = 1 / a.n;
      const double mx = a.px * inv, my = a.py * inv, mnx = a.nx * inv, mny = a.ny * inv;
      const double nn = std::sqrt(mnx * mnx + mny * mny);
      if (!(nn > 0.5)) continue;  // normals disagree: not one smooth edge
      const double tx = -mny / nn, ty = mnx / nn;
      // cov(P.t, n.t) and var(P.t) from the second moments.
      const double cxx = a.pxpx * inv - mx * mx, cxy = a.pxpy * inv - mx * my, cyy = a.pypy * inv - my * my;
      const double dxx = a.pxnx * inv - mx * mnx, dxy = a.pxny * inv - mx * mny;
      const double dyx = a.pynx * inv - my * mnx, dyy = a.pyny * inv - my * mny;
      const double var_s = tx * tx * cxx + 2 * tx * ty * cxy + ty * ty * cyy;
      const double cov = tx * (dxx * tx + dxy * ty) + ty * (dyx * tx + dyy * ty);
      if (!(var_s > 4.0)) continue;  // too short a piece of edge (< ~7 px)
      curv[static_cast<std::size_t>(cy * gw + cx)] = -cov / var_s;
    }
  for (Record& r : recs) {
    const auto [cx, cy] = cell_xy(r);
    const double c = curv[static_cast<std::size_t>(cy * gw + cx)];
    // No estimate: assume straight. Radii below 10 px are outside the
    // first-order model; clamp.
    r.curv = std::isfinite(c) ? std::clamp(c, -0.1, 0.1) : 0.0;
  }
}

// Centre of the densest part of a sample: the median of the shortest window
// holding `fraction` of the sorted values. Unlike the median it finds the
// cluster of clean candidates even when more than half are corrupted (at 1 %
// impulse density most 9x9 windows hold one), because corrupted values are
// spread out while clean ones agree.
double mode_center(std::vector<double>& v, double fraction) {
  std::erase_if(v, [](double x) { return !std::isfinite(x); });
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t h = std::max<std::size_t>(2, static_cast<std::size_t>(fraction * static_cast<double>(v.size())));
  if (h >= v.size()) return v[v.size() / 2];
  std::size_t best = 0;
  for (std::size_t i = 1; i + h <= v.size(); ++i)
    if (v[i + h - 1] - v[i] < v[best + h - 1] - v[best]) best = i;
  return v[best + h / 2];
}

double median_inplace(std::vector<double>& v) {
  if (v.empty()) return kNaN;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

// ---------------------------------------------------------------------------

MaskSet make_masks(int N) {
  if (N < 3 || N > 31 || N % 2 == 0)
    throw std::invalid_argument("zernike::make_masks: window " + std::to_string(N) + " must be odd and in [3, 31]");
  MaskSet m;
  m.N = N;
  cv::Mat* mats[kMoments] = {&m.M00, &m.M11re, &m.M11im, &m.M20, &m.M31re, &m.M31im, &m.M40};
  for (cv::Mat* mat : mats) *mat = cv::Mat::zeros(N, N, CV_64F);
  const GaussLegendre gl = gauss_legendre(24);
  const double c = (N - 1) / 2.0, px = 2.0 / N;
  double v[kMoments];
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const double xc = (j - c) * px, yc = (i - c) * px;
      integrate_pixel(xc - px / 2, xc + px / 2, yc - px / 2, yc + px / 2, gl, v);
      for (int k = 0; k < kMoments; ++k) mats[k]->at<double>(i, j) = v[k];
    }
  return m;
}

Moments moments_at(const cv::Mat& gray, const MaskSet& masks, cv::Point p) {
  Moments out;
  const int r = masks.N / 2;
  if (gray.channels() != 1 || p.x - r < 0 || p.y - r < 0 || p.x + r >= gray.cols || p.y + r >= gray.rows) return out;
  const int depth = gray.depth();
  if (depth != CV_8U && depth != CV_16U && depth != CV_32F && depth != CV_64F) return out;
  double z[kMoments] = {0, 0, 0, 0, 0, 0, 0};
  const cv::Mat* mats[kMoments] = {&masks.M00,   &masks.M11re, &masks.M11im, &masks.M20,
                                   &masks.M31re, &masks.M31im, &masks.M40};
  for (int i = 0; i < masks.N; ++i)
    for (int j = 0; j < masks.N; ++j) {
      const int y = p.y - r + i, x = p.x - r + j;
      double v = 0;
      switch (depth) {
        case CV_8U: v = gray.at<std::uint8_t>(y, x); break;
        case CV_16U: v = gray.at<std::uint16_t>(y, x); break;
        case CV_32F: v = gray.at<float>(y, x); break;
        default: v = gray.at<double>(y, x); break;
      }
      for (int k = 0; k < kMoments; ++k) z[k] += v * mats[k]->at<double>(i, j);
    }
  out.Z00 = z[0];
  out.Z11 = {z[1], z[2]};
  out.Z20 = z[3];
  out.Z31 = {z[4], z[5]};
  out.Z40 = z[6];
  return out;
}

EdgeDetector::EdgeDetector(EdgeParams params) : params_(params) {
  if (params_.op == Operator::classic) {
    if (params_.window < 3 || params_.window > 15 || params_.window % 2 == 0)
      throw std::invalid_argument("zernike: edges.window = " + std::to_string(params_.window) +
                                  " must be odd and in [3, 15]");
    classic_n_ = params_.window;
  }
  m7_ = make_masks(7);
  m9_ = make_masks(9);
  packed7_ = pack(m7_);
  packed9_ = pack(m9_);
  auto packed_for = [&](int n) { return n == 7 ? packed7_ : (n == 9 ? packed9_ : pack(make_masks(n))); };
  packed_classic_ = packed_for(classic_n_);
  packed_partner_ = packed_for(classic_n_ + 2);
  for (int level = 0; level < kWindowLevels; ++level) {
    const int n = window_of_level(level);
    level_masks_[static_cast<std::size_t>(level)] = {packed_for(n), packed_for(n + 2)};
  }
  (void)ModelTable::get();  // build the process-wide model tables now, not on the first frame
}

namespace {

// Edge width estimation (see the header). Two stages on a strided subsample:
//  1. sigma_Q: the width at which Gao's Z31 estimate agrees with the Z20
//     estimate (densest cluster of per-candidate residuals; Q = Z'31/Z'11 rises by
//     ~1.2 s^2 with the blur, s in unit-disk units). Strong per-candidate
//     signal, so it is the starting point, and the width Gao's estimate is
//     inverted with later.
//  2. sigma_R: the width at which the Z20 estimates of the two window sizes
//     agree (densest cluster of the per-candidate roots of d_N - d_{N+2}). Both windows shrink the
//     same offset differently, so only the right width makes them agree. This
//     is the width the Z20 estimates (the positions) are corrected with: it
//     also absorbs the part of the pixel's own area sampling that acts like a
//     blur on Z20 (~1/6 px^2 plus a little), which Z31 sees differently.
struct WidthEstimate {
  double var_q = 0, var_r = 0;  // px^2
  int samples = 0;
  bool ok = false;
};

WidthEstimate estimate_width(const std::vector<Record>& recs, double half_a, double half_b, Scratch& sc,
                             const EdgeDetector::WidthSeed* seed) {
  constexpr double kModeFraction = 0.3;
  WidthEstimate we;
  constexpr std::size_t kMaxSamples = 320;
  const std::size_t stride = std::max<std::size_t>(1, (recs.size() + kMaxSamples - 1) / kMaxSamples);
  const double var_max = std::pow(ModelTable::s_max() * half_a, 2);
  std::vector<double>& w = sc.work;
  w.clear();
  for (std::size_t i = 0; i < recs.size(); i += stride) {
    const Record& r = recs[i];
    for (const auto& [m, h] : {std::pair{&r.m7, half_a}, std::pair{&r.m9, half_b}}) {
      const double R = m->z20 / m->z11, Q = m->z31 / m->z11;
      w.push_back(((Q + 0.2) / 1.2 - R * R) * h * h);
    }
  }
  we.samples = static_cast<int>(w.size() / 2);
  if (we.samples < 8) return we;
  Slice &sa = sc.slice_a, &sb = sc.slice_b, &sa2 = sc.slice_c, &sb2 = sc.slice_d;
  // Seeded: start at last frame's width and take one step per stage (the
  // iteration's fixed point moves only by this frame's noise).
  const bool seeded =
      seed && std::isfinite(seed->var_q) && std::isfinite(seed->var_r) && seed->var_q >= 0 && seed->var_r >= 0;
  double var = seeded ? std::clamp(seed->var_q, 0.0, var_max) : std::clamp(mode_center(w, kModeFraction), 0.0, var_max);
  for (int it = 0; it < (seeded ? 1 : 3); ++it) {
    const double sg = std::sqrt(var);
    sa.build(sg / half_a);
    sb.build(sg / half_b);
    w.clear();
    for (std::size_t i = 0; i < recs.size(); i += stride) {
      const Record& r = recs[i];
      for (const auto& [m, h, sl] : {std::tuple{&r.m7, half_a, &sa}, std::tuple{&r.m9, half_b, &sb}}) {
        const double c = r.curv * h;
        const double u = sl->u_from_R(m->z20 / m->z11, c);
        if (std::isfinite(u)) w.push_back((m->z31 / m->z11 - sl->q_model(u, c)) * h * h / 1.2);
      }
    }
    const double step = mode_center(w, kModeFraction);
    if (!std::isfinite(step)) break;
    const double next = std::clamp(var + step, 0.0, var_max);
    const bool done = std::abs(next - var) < 1e-6;
    var = next;
    if (done) break;
  }
  we.var_q = var;
  if (seeded) var = std::clamp(seed->var_r, 0.0, var_max);

  // Stage 2: the window disagreement r_i(v) = d_N - d_{N+2} is close to
  // linear in v = sigma^2, so each candidate gives its own root
  // v_i = v - r_i / J_i (J by a finite difference); the densest cluster of
  // roots, among the candidates with the larger half of |J| (offsets away from
  // the centre, where the windows differ most), is the common width.
  constexpr double kEps = 0.02;  // px^2
  std::vector<double>& res = sc.work;
  std::vector<double>& jac = sc.work2;
  std::vector<double>& roots = sc.work3;
  auto residuals = [&](double v, Slice& a, Slice& b, std::vector<double>& o) {
    a.build(std::sqrt(v) / half_a, false);
    b.build(std::sqrt(v) / half_b, false);
    o.clear();
    for (std::size_t i = 0; i < recs.size(); i += stride) {
      const Record& r = recs[i];
      const double da = half_a * a.u_from_R(r.m7.z20 / r.m7.z11, r.curv * half_a);
      const double db = half_b * b.u_from_R(r.m9.z20 / r.m9.z11, r.curv * half_b);
      o.push_back(da - db);  // NaN when outside the table; skipped below
    }
  };
  for (int it = 0; it < (seeded ? 1 : 2); ++it) {
    residuals(var, sa, sb, res);
    residuals(var + kEps, sa2, sb2, jac);
    std::vector<double>& absj = sc.work4;
    absj.clear();
    for (std::size_t i = 0; i < res.size(); ++i) {
      jac[i] = (jac[i] - res[i]) / kEps;
      if (std::isfinite(jac[i])) absj.push_back(std::abs(jac[i]));
    }
    if (absj.size() < 8) break;
    const double jmin = median_inplace(absj);
    roots.clear();
    for (std::size_t i = 0; i < res.size(); ++i)
      if (std::isfinite(res[i]) && std::abs(jac[i]) >= jmin && jmin > 0) roots.push_back(var - res[i] / jac[i]);
    const double next = mode_center(roots, kModeFraction);
    if (!std::isfinite(next)) break;
    const bool done = std::abs(next - var) < 1e-4;
    var = std::clamp(next, 0.0, var_max);
    if (done) break;
  }
  we.var_r = var;
  we.ok = true;
  return we;
}

}  // namespace

EdgeScratch::EdgeScratch() : impl_(std::make_unique<Impl>()) {}
EdgeScratch::~EdgeScratch() = default;
EdgeScratch::EdgeScratch(const EdgeScratch&) : EdgeScratch() {}
EdgeScratch& EdgeScratch::operator=(const EdgeScratch&) { return *this; }
EdgeScratch::EdgeScratch(EdgeScratch&&) noexcept = default;
EdgeScratch& EdgeScratch::operator=(EdgeScratch&&) noexcept = default;

EdgeStats EdgeDetector::detect(const cv::Mat& gray, std::span<const cv::Point> candidates,
                               std::vector<EdgePoint>& out) const {
  EdgeScratch scratch;
  return detect(gray, candidates, out, nullptr, scratch);
}

EdgeStats EdgeDetector::detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out,
                               const WidthSeed* seed) const {
  EdgeScratch scratch;
  return detect(gray, candidates, out, seed, scratch);
}

namespace {

// What one detect() call runs: the window pair, its masks and the decisions
// the parameters imply.
struct DetectPlan {
  bool improved = true;  // 7x7 + 9x9 (else the classic single window)
  bool estimate = true;  // width estimated from the data
  bool partner = true;   // the N + 2 window is evaluated (improved, or the width estimate)
  int n_main = 7, n_partner = 9;
  double half_main = 3.5, half_partner = 4.5;
  int r_load = 4;  // window radius a candidate needs inside the image
  // The spread test's limit. The three estimates' noise in px grows with the
  // window (the same image noise spread over a wider edge), so a defocus
  // level's wider pair scales it by N / 7; the 7x7 / 9x9 pair keeps
  // edges.max_spread_px.
  double max_spread_px = 0.25;
  const float* packed_main = nullptr;
  const float* packed_part = nullptr;
};

// Pass 1: moments. The step estimate of the main window gates the candidates;
// the gate is loose (blur shrinks the step offset, it never enlarges it) and
// the final decision is taken after the width and curvature are known.
void gather_moments(const cv::Mat& gray, std::span<const cv::Point> candidates, const DetectPlan& pl,
                    const EdgeParams& params, std::vector<Record>& recs, EdgeStats& st) {
  const double gate_offset = params.max_offset_px + 0.1;
  const double gate_contrast = 0.5 * params.min_contrast;
  const double half_main = pl.half_main;
  double z[kMoments];
  for (const cv::Point& p : candidates) {
    if (!window_fits(gray, p, pl.r_load)) {
      ++st.skipped_border;
      continue;
    }
    correlate(gray, p, pl.packed_main, pl.n_main, z);
    // The offset gate first, in squares (|Z20| h <= g |Z11|): most candidates
    // fail it, and they need no square root or division.
    const double mag2 = z[1] * z[1] + z[2] * z[2];
    if (mag2 > 0 && !(z[3] * z[3] * (half_main * half_main) <= gate_offset * gate_offset * mag2)) {
      ++st.rejected_offset;
      continue;
    }
    const WindowMoments wm = rotate(z);
    if (!wm.valid) {
      ++st.rejected_contrast;
      continue;
    }
    const double r = wm.z20 / wm.z11;
    if (!(std::abs(r) * half_main <= gate_offset)) {
      ++st.rejected_offset;
      continue;
    }
    const double h2 = std::max(1e-6, 1 - r * r);
    const double k_step = 1.5 * wm.z11 / (h2 * std::sqrt(h2));
    if (!(k_step >= gate_contrast)) {
      ++st.rejected_contrast;
      continue;
    }
    WindowMoments m9;
    if (pl.partner) {
      correlate(gray, p, pl.packed_part, pl.n_partner, z);
      m9 = rotate(z);
      if (!m9.valid) {
        ++st.rejected_contrast;
        continue;
      }
    }
    Record& rec = recs.emplace_back();
    rec.p = p;
    rec.m7 = wm;
    rec.m9 = m9;
    rec.ax = p.x + half_main * r * wm.nx;
    rec.ay = p.y + half_main * r * wm.ny;
  }
}

// Pass 3: the edge width (given, or estimated from the records), written to
// the stats; builds the model slices pass 4 inverts the moments with.
void choose_width(const DetectPlan& pl, const EdgeParams& params, const EdgeDetector::WidthSeed* seed, Scratch& sc,
                  EdgeStats& st) {
  double var_r = 0, var_q = 0;  // effective sigma^2 for the Z20 and the Z31 estimates, px^2
  if (params.ramp_correction) {
    if (!pl.estimate) {
      var_r = var_q = params.edge_width_px * params.edge_width_px / 3;
    } else {
      const WidthEstimate we = estimate_width(sc.recs, pl.half_main, pl.half_partner, sc, seed);
      st.width_samples = we.samples;
      if (we.ok) {
        var_r = we.var_r;
        var_q = we.var_q;
        st.width_estimated = true;
      }
    }
  }
  st.width_var_r = var_r;
  st.width_var_q = var_q;
  st.edge_width_px = std::sqrt(3 * var_r);
  st.blur_sigma_px = std::sqrt(std::max(0.0, var_r - kPixelVariance));
  sc.slice_a.build(std::sqrt(var_r) / pl.half_main);
  if (pl.improved) {
    sc.slice_b.build(std::sqrt(var_r) / pl.half_partner);
    sc.slice_q.build(std::sqrt(var_q) / pl.half_main);
  }
}

// Pass 4: final estimates; contrast, offset and spread tests.
void final_estimates(const DetectPlan& pl, const EdgeParams& params, Scratch& sc, EdgeStats& st) {
  const Slice& slice_main = sc.slice_a;
  const Slice& slice_part = sc.slice_b;
  const Slice& slice_q = sc.slice_q;
  const double half_main = pl.half_main, half_partner = pl.half_partner;
  std::vector<Final>& fin = sc.finals;
  fin.clear();
  for (const Record& r : sc.recs) {
    const double c_main = r.curv * half_main;
    const double u_main = slice_main.u_from_R(r.m7.z20 / r.m7.z11, c_main);
    if (!std::isfinite(u_main)) {
      ++st.rejected_offset;
      continue;
    }
    Final f;
    EdgePoint& e = f.e;
    e.nx = r.m7.nx;
    e.ny = r.m7.ny;
    e.curvature = r.curv;
    double d = 0, k = 0;
    if (!pl.improved) {
      d = half_main * u_main;
      k = r.m7.z11 / slice_main.k_unit(u_main, c_main);
    } else {
      // l1: 7x7 Z20 estimate; l2: Gao's Z31 estimate (|l|, sign of l1, which
      // includes the curvature correction); l3: 9x9 Z20 estimate. In pixels:
      // the same offset is l9 = (7/9) l7 in unit-disk units.
      const double l1 = half_main * u_main;
      const double a2 = slice_q.absu_from_Q(r.m7.z31 / r.m7.z11, c_main, u_main);
      const double c9 = r.curv * half_partner;
      const double u3 = slice_part.u_from_R(r.m9.z20 / r.m9.z11, c9);
      if (!std::isfinite(a2) || !std::isfinite(u3)) {
        ++st.rejected_spread;
        continue;
      }
      const double l2 = (u_main < 0 ? -a2 : a2) * half_main, l3 = u3 * half_partner;
      e.spread_px = (std::abs(l1 - l2) + std::abs(l1 - l3) + std::abs(l2 - l3)) / 3;
      // The position is the mean of the two Z20 estimates. Gao's Z31 estimate
      // takes part in the consistency test only: it is a square root of
      // (5 Z'31/Z'11 + 1)/6 - s^2, so near the centre and under blur it carries
      // far more noise than the Z20 estimates (measured on blurred straight
      // edges: RMS 0.0069 px with it in the mean, 0.0052 px without, sigma 1 px),
      // while a corrupted window still shows up as disagreement.
      d = 0.5 * (l1 + l3);
      const double k1 = r.m7.z11 / slice_main.k_unit(u_main, c_main);
      const double k2 = r.m9.z11 / slice_part.k_unit(u3, c9);
      k = 0.5 * (k1 + k2);
      f.d13 = std::abs(l1 - l3);
      f.dk = std::abs(k1 - k2) / (k1 + k2);
    }
    if (!(k >= params.min_contrast)) {
      ++st.rejected_contrast;
      continue;
    }
    if (!(std::abs(d) <= params.max_offset_px)) {
      ++st.rejected_offset;
      continue;
    }
    if (pl.improved && !(e.spread_px <= pl.max_spread_px)) {
      ++st.rejected_spread;
      continue;
    }
    e.offset_px = d;
    e.contrast = k;
    e.x = r.p.x + d * e.nx;
    e.y = r.p.y + d * e.ny;
    fin.push_back(f);
  }
}

// Pass 5 (improved): window agreement. A clean blurred step gives the same
// offset and step height in the 7x7 and 9x9 windows to within the image
// noise; an impulse (salt/pepper, dust) inside the windows weighs differently
// in the two and breaks the agreement long before it breaks the paper's
// spread test (measured at 1 % salt/pepper density: the spread test at 0.25 px
// keeps windows with 0.17 px RMS error, these tests keep 0.008 px RMS, as on
// clean edges). The limits adapt to the noise of this call. They are scaled
// from the 20th percentile over the candidates, not the median: at 1 %
// impulse density half of all 9x9 windows hold an impulse, and the lower
// quantile still comes from clean ones. For a half-normal disagreement
// 10 x p20 is its 99th percentile. Floors cover noise-free images.
void window_agreement(const DetectPlan& pl, Scratch& sc, std::vector<EdgePoint>& out, EdgeStats& st) {
  std::vector<Final>& fin = sc.finals;
  if (pl.improved && !fin.empty()) {
    constexpr double kAgreeFactor = 10.0, kQuantile = 0.2, kFloorPx = 0.005, kFloorK = 0.001;
    std::vector<double>& w = sc.work;
    auto quantile = [&](double Final::*field) {
      w.clear();
      for (const Final& f : fin) w.push_back(f.*field);
      const auto it = w.begin() + static_cast<std::ptrdiff_t>(kQuantile * static_cast<double>(w.size() - 1));
      std::nth_element(w.begin(), it, w.end());
      return *it;
    };
    st.agreement_limit_px = std::max(kFloorPx, kAgreeFactor * quantile(&Final::d13));
    st.contrast_agreement_limit = std::max(kFloorK, kAgreeFactor * quantile(&Final::dk));
  }
  for (const Final& f : fin) {
    if (pl.improved && (f.d13 > st.agreement_limit_px || f.dk > st.contrast_agreement_limit)) {
      ++st.rejected_spread;
      continue;
    }
    out.push_back(f.e);
    ++st.accepted;
  }
}

}  // namespace

int EdgeDetector::level_for_width(double var_r) const {
  if (params_.op != Operator::improved || !(var_r > 0)) return 0;
  const double sg = std::sqrt(var_r);
  for (int level = 0; level < kWindowLevels; ++level)
    if (sg <= kMaxWidthPerHalfWindow * 0.5 * window_of_level(level)) return level;
  return kWindowLevels - 1;
}

bool EdgeDetector::width_at_limit(const EdgeStats& st, int level) {
  // The estimate is clamped to the model table's widest s (0.8 of the main
  // window's half width): at the clamp the true width may be anything wider.
  const double lim = kModelWidthPerHalfWindow * 0.5 * window_of_level(level);
  return st.width_estimated && st.width_var_r >= 0.98 * lim * lim;
}

EdgeStats EdgeDetector::detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out,
                               const WidthSeed* seed, EdgeScratch& scratch) const {
  return detect(gray, candidates, out, seed, scratch, 0);
}

EdgeStats EdgeDetector::detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out,
                               const WidthSeed* seed, EdgeScratch& scratch, int level) const {
  EdgeStats st;
  st.candidates = static_cast<int>(candidates.size());
  const int t = gray.type();
  if (gray.empty() || (t != CV_8UC1 && t != CV_16UC1 && t != CV_32FC1)) {
    st.skipped_border = st.candidates;  // nothing can be measured on this image
    return st;
  }
  DetectPlan pl;
  pl.improved = params_.op == Operator::improved;
  pl.estimate = params_.ramp_correction && params_.edge_width_px < 0;
  // The partner window (N + 2) is needed by the improved operator's l3 and by
  // the width estimate.
  pl.partner = pl.improved || pl.estimate;
  level = pl.improved ? std::clamp(level, 0, kWindowLevels - 1) : 0;
  pl.n_main = pl.improved ? window_of_level(level) : classic_n_;
  pl.n_partner = pl.n_main + 2;
  pl.half_main = pl.n_main / 2.0;
  pl.half_partner = pl.n_partner / 2.0;
  pl.r_load = pl.partner ? pl.n_partner / 2 : pl.n_main / 2;
  const auto& lm = level_masks_[static_cast<std::size_t>(level)];
  pl.packed_main = pl.improved ? lm.first.data() : packed_classic_.data();
  pl.packed_part = pl.improved ? lm.second.data() : packed_partner_.data();
  st.window_px = pl.n_main;
  pl.max_spread_px = params_.max_spread_px * (pl.improved ? pl.n_main / 7.0 : 1.0);

  Scratch& sc = *scratch.impl_;
  sc.recs.clear();
  sc.recs.reserve(candidates.size());
  // Candidates beyond max_offset_px are rejected, so the model is only needed a
  // little beyond it (room for the curvature and width corrections).
  const double u_max = std::min(0.9, (params_.max_offset_px + 0.75) / pl.half_main);
  for (Slice* sl : {&sc.slice_a, &sc.slice_b, &sc.slice_c, &sc.slice_d, &sc.slice_q}) sl->set_range(u_max);

  gather_moments(gray, candidates, pl, params_, sc.recs, st);                                // pass 1
  if (params_.curvature_correction && sc.recs.size() >= 5) estimate_curvature(sc.recs, sc);  // pass 2
  choose_width(pl, params_, seed, sc, st);                                                   // pass 3
  final_estimates(pl, params_, sc, st);                                                      // pass 4
  window_agreement(pl, sc, out, st);                                                         // pass 5
  return st;
}

}  // namespace sphered::zernike
