#include "sim/checkerboard.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <iterator>
#include <limits>
#include <random>

#include <opencv2/imgproc.hpp>

namespace sphered::sim {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Distorted pixel <-> normalised coordinates with the distortion Jacobian.
struct Undistorted {
  cv::Point2d xn;
  cv::Matx22d dpix_dxn;  // d(distorted pixel) / d(normalised)
};

// distort(x) and its Jacobian in pixel units.
void distort_with_jacobian(const CameraModel& c, cv::Point2d x, cv::Point2d& px, cv::Matx22d& J) {
  const double k1 = c.dist[0], k2 = c.dist[1], p1 = c.dist[2], p2 = c.dist[3], k3 = c.dist[4];
  const double r2 = x.x * x.x + x.y * x.y;
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2);
  const double xd = x.x * radial + 2 * p1 * x.x * x.y + p2 * (r2 + 2 * x.x * x.x);
  const double yd = x.y * radial + p1 * (r2 + 2 * x.y * x.y) + 2 * p2 * x.x * x.y;
  px = {c.fx * xd + c.cx, c.fy * yd + c.cy};
  const double j11 = radial + 2 * x.x * x.x * dradial + 2 * p1 * x.y + 6 * p2 * x.x;
  const double j12 = 2 * x.x * x.y * dradial + 2 * p1 * x.x + 2 * p2 * x.y;
  const double j22 = radial + 2 * x.y * x.y * dradial + 6 * p1 * x.y + 2 * p2 * x.x;
  J = cv::Matx22d(c.fx * j11, c.fx * j12, c.fy * j12, c.fy * j22);
}

// Newton from a nearby seed. Neighbouring pixels' solutions are within a pixel
// of the answer, so two or three steps reach 1e-10 px; the exact but slower
// CameraModel::undistort_to_normalized seeds the first point of a sweep.
Undistorted undistort_from(const CameraModel& c, cv::Point2d target, cv::Point2d x) {
  Undistorted u;
  cv::Point2d px;
  for (int it = 0; it < 12; ++it) {
    distort_with_jacobian(c, x, px, u.dpix_dxn);
    const cv::Point2d e = px - target;
    if (e.x * e.x + e.y * e.y < 1e-22) break;
    const cv::Matx22d& J = u.dpix_dxn;
    const double det = J(0, 0) * J(1, 1) - J(0, 1) * J(1, 0);
    if (std::abs(det) < 1e-300) break;
    x.x -= (J(1, 1) * e.x - J(0, 1) * e.y) / det;
    x.y -= (-J(1, 0) * e.x + J(0, 0) * e.y) / det;
  }
  u.xn = x;
  return u;
}

// Pixel -> board plane through the inverse homography of H = [r1 r2 t].
struct BoardMap {
  cv::Matx33d Hinv;
  // Board coordinates of the ray through normalised xn; false when the ray
  // meets the plane behind the camera (or runs parallel to it).
  bool uv(cv::Point2d xn, cv::Point2d& out, cv::Matx22d* duv_dxn = nullptr) const {
    const cv::Vec3d w = Hinv * cv::Vec3d(xn.x, xn.y, 1.0);
    if (!(w[2] > 1e-12)) return false;
    const double iw = 1.0 / w[2];
    out = {w[0] * iw, w[1] * iw};
    if (duv_dxn) {
      const double iw2 = iw * iw;
      *duv_dxn =
          cv::Matx22d((Hinv(0, 0) * w[2] - w[0] * Hinv(2, 0)) * iw2, (Hinv(0, 1) * w[2] - w[0] * Hinv(2, 1)) * iw2,
                      (Hinv(1, 0) * w[2] - w[1] * Hinv(2, 0)) * iw2, (Hinv(1, 1) * w[2] - w[1] * Hinv(2, 1)) * iw2);
    }
    return true;
  }
};

BoardMap make_map(const BoardPose& pose) {
  const cv::Matx33d& R = pose.R;
  const cv::Matx33d H(R(0, 0), R(0, 1), pose.t[0], R(1, 0), R(1, 1), pose.t[1], R(2, 0), R(2, 1), pose.t[2]);
  return {H.inv()};
}

// The board's colour as a function of board coordinates.
struct Pattern {
  double sq, umin_sq, umax_sq, vmin_sq, vmax_sq;  // squares' extent
  double umin, umax, vmin, vmax;                  // with margin
  double black, white, background;
  std::vector<double> ub, vb;  // sorted coordinates where the colour may change

  explicit Pattern(const BoardSceneSpec& s) {
    const BoardGeometry& b = s.board;
    sq = b.square_mm;
    umin_sq = -sq, umax_sq = b.cols * sq, vmin_sq = -sq, vmax_sq = b.rows * sq;
    umin = umin_sq - b.margin_mm, umax = umax_sq + b.margin_mm;
    vmin = vmin_sq - b.margin_mm, vmax = vmax_sq + b.margin_mm;
    black = s.black, white = s.white, background = s.background;
    ub.push_back(umin);
    for (int k = -1; k <= b.cols; ++k) ub.push_back(k * sq);
    ub.push_back(umax);
    vb.push_back(vmin);
    for (int k = -1; k <= b.rows; ++k) vb.push_back(k * sq);
    vb.push_back(vmax);
    std::sort(ub.begin(), ub.end());
    std::sort(vb.begin(), vb.end());
  }

  double colour(double u, double v) const {
    if (u < umin || u > umax || v < vmin || v > vmax) return background;
    if (u < umin_sq || u > umax_sq || v < vmin_sq || v > vmax_sq) return white;
    const auto i = static_cast<long>(std::floor(u / sq)) + 1, j = static_cast<long>(std::floor(v / sq)) + 1;
    return ((i + j) % 2 == 0) ? black : white;
  }

  // Distance to the nearest line where the colour may change (hot: once per pixel).
  double gap(double x, double lo_sq, double hi_sq, double lo, double hi) const {
    double d = std::min(std::abs(x - lo), std::abs(x - hi));
    const double k = std::clamp(std::round(x / sq), lo_sq / sq, hi_sq / sq);
    return std::min(d, std::abs(x - k * sq));
  }
  double gap_u(double u) const { return gap(u, umin_sq, umax_sq, umin, umax); }
  double gap_v(double v) const { return gap(v, vmin_sq, vmax_sq, vmin, vmax); }
  // Boundaries strictly inside (lo, hi); returns how many (stops counting at 2).
  static int crossing(const std::vector<double>& bounds, double lo, double hi, double& first) {
    auto it = std::upper_bound(bounds.begin(), bounds.end(), lo);
    int n = 0;
    for (; it != bounds.end() && *it < hi && n < 2; ++it) {
      if (n == 0) first = *it;
      ++n;
    }
    return n;
  }
};

// Area of the unit pixel [-0.5, 0.5]^2 where a.x * dx + a.y * dy + c < 0 for
// every given half-plane: Sutherland-Hodgman clipping of the square.
double clipped_area(std::initializer_list<cv::Vec3d> halfplanes) {
  std::array<cv::Point2d, 12> poly{cv::Point2d{-0.5, -0.5}, {0.5, -0.5}, {0.5, 0.5}, {-0.5, 0.5}};
  std::array<cv::Point2d, 12> next{};
  int n = 4;
  for (const cv::Vec3d& h : halfplanes) {
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const cv::Point2d a = poly[i], b = poly[(i + 1) % n];
      const double fa = h[0] * a.x + h[1] * a.y + h[2], fb = h[0] * b.x + h[1] * b.y + h[2];
      if (fa < 0) next[m++] = a;
      if ((fa < 0) != (fb < 0)) {
        const double s = fa / (fa - fb);
        next[m++] = a + s * (b - a);
      }
    }
    n = m;
    poly = next;
    if (n == 0) return 0;
  }
  double area2 = 0;
  for (int i = 0; i < n; ++i) area2 += poly[i].x * poly[(i + 1) % n].y - poly[(i + 1) % n].x * poly[i].y;
  return std::abs(area2) * 0.5;
}

// Value of one pixel from its exact centre mapping and Jacobian (pixel -> board).
double pixel_value(const Pattern& pat, cv::Point2d uv0, const cv::Matx22d& J) {
  const double eu = 0.5 * (std::abs(J(0, 0)) + std::abs(J(0, 1)));
  const double ev = 0.5 * (std::abs(J(1, 0)) + std::abs(J(1, 1)));
  double U = 0, V = 0;
  const int nu = Pattern::crossing(pat.ub, uv0.x - eu, uv0.x + eu, U);
  const int nv = Pattern::crossing(pat.vb, uv0.y - ev, uv0.y + ev, V);
  if (nu == 0 && nv == 0) return pat.colour(uv0.x, uv0.y);
  if (nu <= 1 && nv <= 1) {
    const double du = 1e-9 * pat.sq;
    // u(dx, dy) - U < 0  <=>  J00 dx + J01 dy + (u0 - U) < 0
    const cv::Vec3d hu(J(0, 0), J(0, 1), uv0.x - U), hv(J(1, 0), J(1, 1), uv0.y - V);
    if (nv == 0) {
      const double a = clipped_area({hu});
      return a * pat.colour(U - du, uv0.y) + (1 - a) * pat.colour(U + du, uv0.y);
    }
    if (nu == 0) {
      const double a = clipped_area({hv});
      return a * pat.colour(uv0.x, V - du) + (1 - a) * pat.colour(uv0.x, V + du);
    }
    const double auv = clipped_area({hu, hv}), au = clipped_area({hu}), av = clipped_area({hv});
    return auv * pat.colour(U - du, V - du) + (au - auv) * pat.colour(U - du, V + du) +
           (av - auv) * pat.colour(U + du, V - du) + (1 - au - av + auv) * pat.colour(U + du, V + du);
  }
  // Squares smaller than a pixel: plain supersampling is as good as anything.
  constexpr int kN = 16;
  double acc = 0;
  for (int sy = 0; sy < kN; ++sy) {
    const double dy = (sy + 0.5) / kN - 0.5;
    for (int sx = 0; sx < kN; ++sx) {
      const double dx = (sx + 0.5) / kN - 0.5;
      acc += pat.colour(uv0.x + J(0, 0) * dx + J(0, 1) * dy, uv0.y + J(1, 0) * dx + J(1, 1) * dy);
    }
  }
  return acc / (kN * kN);
}

cv::Rect board_bbox(const BoardSceneSpec& s, const Pattern& pat, bool& all_in_front) {
  const cv::Matx33d& R = s.pose.R;
  constexpr int kPerEdge = 64;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  all_in_front = true;
  const std::array<cv::Point2d, 5> outline{cv::Point2d{pat.umin, pat.vmin},
                                           {pat.umax, pat.vmin},
                                           {pat.umax, pat.vmax},
                                           {pat.umin, pat.vmax},
                                           {pat.umin, pat.vmin}};
  for (int e = 0; e < 4; ++e) {
    for (int k = 0; k < kPerEdge; ++k) {
      const cv::Point2d b = outline[e] + (outline[e + 1] - outline[e]) * (double(k) / kPerEdge);
      const cv::Vec3d X = R * cv::Vec3d(b.x, b.y, 0) + s.pose.t;
      if (!(X[2] > 1e-6)) {
        all_in_front = false;
        continue;
      }
      const cv::Point2d p = s.camera.project(X);
      x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
    }
  }
  if (x0 > x1) return {};
  // Straight board edges bend under distortion between the samples: pad.
  const int ix0 = static_cast<int>(std::floor(x0)) - 2, iy0 = static_cast<int>(std::floor(y0)) - 2;
  const int ix1 = static_cast<int>(std::ceil(x1)) + 3, iy1 = static_cast<int>(std::ceil(y1)) + 3;
  return {ix0, iy0, ix1 - ix0, iy1 - iy0};
}

}  // namespace

BoardTruth board_truth(const BoardSceneSpec& s) {
  BoardTruth t;
  const Pattern pat(s);
  bool in_front = true;
  t.bbox = board_bbox(s, pat, in_front);
  const int pad = static_cast<int>(std::ceil(3 * s.blur_sigma_px)) + 1;
  const cv::Rect padded(t.bbox.x - pad, t.bbox.y - pad, t.bbox.width + 2 * pad, t.bbox.height + 2 * pad);
  t.fully_visible = in_front && t.bbox.area() > 0 && (padded & cv::Rect({0, 0}, s.size)) == padded;
  for (int j = 0; j < s.board.rows; ++j) {
    for (int i = 0; i < s.board.cols; ++i) {
      const cv::Point3d b(i * s.board.square_mm, j * s.board.square_mm, 0);
      t.corners_board_mm.push_back(b);
      const cv::Vec3d X = s.pose.R * cv::Vec3d(b.x, b.y, b.z) + s.pose.t;
      t.corners_px.push_back(X[2] > 0 ? s.camera.project(X) : cv::Point2d(NAN, NAN));
    }
  }
  return t;
}

namespace {

// Coverage of the pixels in `work` (image coordinates) into a work-sized
// float image; pixels the board does not touch hold the background.
cv::Mat coverage_in(const BoardSceneSpec& s, const BoardTruth& truth, cv::Rect work) {
  CV_Assert(s.size.width > 0 && s.size.height > 0 && s.board.cols >= 2 && s.board.rows >= 2 && s.board.square_mm > 0 &&
            s.board.margin_mm >= 0);
  const Pattern pat(s);
  const BoardMap map = make_map(s.pose);
  cv::Mat img(work.size(), CV_32F, cv::Scalar(s.background));
  const cv::Rect roi = truth.bbox & work;
  if (roi.area() == 0) return img;

  // Exact mapping on a coarse grid; bilinear interpolation between nodes tells
  // which pixels lie well inside one square (the vast majority), and only the
  // rest get the exact per-pixel treatment. The interpolation error over a
  // cell is ~1e-3 px here, far inside the safety factor of the purity test.
  constexpr int G = 8;
  const int gw = roi.width / G + 2, gh = roi.height / G + 2;
  std::vector<cv::Point2d> guv(static_cast<std::size_t>(gw * gh)), gxn(guv.size());
  std::vector<unsigned char> gok(guv.size(), 0);
  cv::Point2d row_seed = s.camera.undistort_to_normalized(cv::Point2d(roi.x, roi.y));
  for (int gy = 0; gy < gh; ++gy) {
    cv::Point2d seed = row_seed;
    for (int gx = 0; gx < gw; ++gx) {
      const cv::Point2d p(roi.x + gx * G, roi.y + gy * G);
      const Undistorted u = undistort_from(s.camera, p, seed);
      seed = u.xn;
      if (gx == 0) row_seed = u.xn;
      const std::size_t k = static_cast<std::size_t>(gy * gw + gx);
      gxn[k] = u.xn;
      gok[k] = map.uv(u.xn, guv[k]) ? 1 : 0;
    }
  }

  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const int gy = (y - roi.y) / G;
    const double fy = double(y - roi.y - gy * G) / G;
    float* row = img.ptr<float>(y - work.y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const int gx = (x - roi.x) / G;
      const double fx = double(x - roi.x - gx * G) / G;
      const std::size_t k00 = static_cast<std::size_t>(gy * gw + gx), k10 = k00 + 1, k01 = k00 + gw, k11 = k01 + 1;
      const double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
      if (gok[k00] && gok[k10] && gok[k01] && gok[k11]) {
        const cv::Point2d uv = w00 * guv[k00] + w10 * guv[k10] + w01 * guv[k01] + w11 * guv[k11];
        const cv::Point2d du_dx = ((1 - fy) * (guv[k10] - guv[k00]) + fy * (guv[k11] - guv[k01])) / G;
        const cv::Point2d du_dy = ((1 - fx) * (guv[k01] - guv[k00]) + fx * (guv[k11] - guv[k10])) / G;
        // Pure when the whole footprint, doubled for safety, stays off every line.
        const double eu = std::abs(du_dx.x) + std::abs(du_dy.x), ev = std::abs(du_dx.y) + std::abs(du_dy.y);
        if (pat.gap_u(uv.x) > eu && pat.gap_v(uv.y) > ev) {
          row[x - work.x] = static_cast<float>(pat.colour(uv.x, uv.y));
          continue;
        }
      }
      const cv::Point2d xn_guess = w00 * gxn[k00] + w10 * gxn[k10] + w01 * gxn[k01] + w11 * gxn[k11];
      const Undistorted u = undistort_from(s.camera, cv::Point2d(x, y), xn_guess);
      cv::Point2d uv0;
      cv::Matx22d duv_dxn;
      if (!map.uv(u.xn, uv0, &duv_dxn)) {
        row[x - work.x] = static_cast<float>(pat.background);
        continue;
      }
      const cv::Matx22d J = duv_dxn * u.dpix_dxn.inv();  // d(board) / d(pixel)
      row[x - work.x] = static_cast<float>(pixel_value(pat, uv0, J));
    }
  }
  return img;
}

}  // namespace

cv::Mat render_checkerboard_coverage(const BoardSceneSpec& s, BoardTruth* truth_out) {
  const BoardTruth truth = board_truth(s);
  if (truth_out) *truth_out = truth;
  return coverage_in(s, truth, cv::Rect({0, 0}, s.size));
}

RenderedBoard render_checkerboard(const BoardSceneSpec& s) {
  RenderedBoard out;
  out.truth = board_truth(s);
  // Only the board's box (plus the blur kernel's reach) is rendered in float;
  // elsewhere the image is flat background, where blurring changes nothing.
  const int r = s.blur_sigma_px > 0 ? static_cast<int>(std::ceil(4 * s.blur_sigma_px)) : 0;
  const cv::Rect work = cv::Rect(out.truth.bbox.x - r, out.truth.bbox.y - r, out.truth.bbox.width + 2 * r,
                                 out.truth.bbox.height + 2 * r) &
                        cv::Rect({0, 0}, s.size);
  cv::Mat f = coverage_in(s, out.truth, work);
  if (r > 0 && work.area() > 0)
    cv::GaussianBlur(f, f, cv::Size(2 * r + 1, 2 * r + 1), s.blur_sigma_px, s.blur_sigma_px, cv::BORDER_REPLICATE);
  // Noise row by row from one seeded stream, then round and saturate: no
  // full-frame float buffers (their page faults cost more than the noise).
  out.image.create(s.size, CV_8UC1);
  cv::RNG rng(s.seed);
  cv::Mat noise(1, s.size.width, CV_32F, cv::Scalar(0));
  const auto bg = static_cast<float>(s.background);
  for (int y = 0; y < s.size.height; ++y) {
    if (s.noise_sigma > 0) rng.fill(noise, cv::RNG::NORMAL, 0.0, s.noise_sigma);
    const float* n = noise.ptr<float>(0);
    unsigned char* o = out.image.ptr<unsigned char>(y);
    const bool in_rows = y >= work.y && y < work.y + work.height;
    const float* fr = in_rows ? f.ptr<float>(y - work.y) : nullptr;
    for (int x = 0; x < s.size.width; ++x) {
      const float v = (in_rows && x >= work.x && x < work.x + work.width) ? fr[x - work.x] : bg;
      o[x] = cv::saturate_cast<unsigned char>(v + n[x]);
    }
  }
  return out;
}

BoardPose board_pose_towards(const CameraModel& camera, const BoardGeometry& board, cv::Point2d target_px,
                             double distance_mm, double tilt_x_deg, double tilt_y_deg, double roll_deg) {
  const double ax = tilt_x_deg * kDeg, ay = tilt_y_deg * kDeg, az = roll_deg * kDeg;
  const cv::Matx33d Rx(1, 0, 0, 0, std::cos(ax), -std::sin(ax), 0, std::sin(ax), std::cos(ax));
  const cv::Matx33d Ry(std::cos(ay), 0, std::sin(ay), 0, 1, 0, -std::sin(ay), 0, std::cos(ay));
  const cv::Matx33d Rz(std::cos(az), -std::sin(az), 0, std::sin(az), std::cos(az), 0, 0, 0, 1);
  BoardPose pose;
  pose.R = Rz * Ry * Rx;
  const cv::Point2d xn = camera.undistort_to_normalized(target_px);
  const cv::Vec3d ray = cv::normalize(cv::Vec3d(xn.x, xn.y, 1.0));
  const cv::Vec3d centre_board((board.cols - 1) * board.square_mm / 2, (board.rows - 1) * board.square_mm / 2, 0);
  pose.t = distance_mm * ray - pose.R * centre_board;
  return pose;
}

std::vector<BoardPose> spread_board_poses(const CameraModel& camera, cv::Size size, const BoardGeometry& board,
                                          int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto uniform = [&rng](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  const double board_w = (board.cols + 1) * board.square_mm + 2 * board.margin_mm;
  const double board_h = (board.rows + 1) * board.square_mm + 2 * board.margin_mm;
  const double board_diag = std::hypot(board_w, board_h);
  const cv::Point2d centre(size.width / 2.0, size.height / 2.0);
  constexpr int kFrameMargin = 8;

  BoardSceneSpec probe;
  probe.camera = camera;
  probe.size = size;
  probe.board = board;
  probe.blur_sigma_px = 2;  // keeps a few pixels between the board and the frame edge
  auto fits = [&](const BoardPose& p) {
    probe.pose = p;
    const BoardTruth t = board_truth(probe);
    const cv::Rect inner(kFrameMargin, kFrameMargin, size.width - 2 * kFrameMargin, size.height - 2 * kFrameMargin);
    return t.fully_visible && (t.bbox & inner) == t.bbox;
  };

  // Region order: the four corners first (they matter most for the radial
  // terms), then the edges, then the centre, round and round.
  const std::array<cv::Point2d, 9> dirs{
      cv::Point2d{-1, -1}, {1, -1}, {1, 1}, {-1, 1}, {0, -1}, {1, 0}, {0, 1}, {-1, 0}, {0, 0}};
  std::vector<BoardPose> poses;
  for (int k = 0; k < count; ++k) {
    const cv::Point2d dir = dirs[static_cast<std::size_t>(k % 9)];
    const double tilt = uniform(20, 45) * (uniform(0, 1) < 0.5 ? -1 : 1);
    const double phi = uniform(0, 2 * std::numbers::pi);
    const bool corner = dir.x != 0 && dir.y != 0;
    // Corner views: little roll and a smaller board, so its outer corners get
    // close to the image corner (the outer inner corners sit a square plus
    // the margin inside the board's edge).
    const double roll = corner ? uniform(-5, 5) : uniform(-25, 25);
    const double tx = tilt * std::cos(phi), ty = tilt * std::sin(phi);
    // Board diagonal spanning this fraction of the image diagonal.
    const double fill = corner ? uniform(0.35, 0.5) : uniform(0.45, 0.75);
    double dist = camera.fx * board_diag / (fill * std::hypot(size.width, size.height));
    auto pose_at = [&](cv::Point2d target) { return board_pose_towards(camera, board, target, dist, tx, ty, roll); };
    cv::Point2d target = centre + cv::Point2d(uniform(-0.05, 0.05) * size.width, uniform(-0.05, 0.05) * size.height);
    while (!fits(pose_at(target))) dist *= 1.1;  // too big for the frame at this tilt: step back
    if (dir != cv::Point2d(0, 0)) {
      // Push the target out as far as the board still fits. A corner view
      // tries a fan of directions and keeps the one that brings a board corner
      // nearest the image corner (the board touches one image edge first, and
      // which push then helps depends on its tilt and the distortion).
      const cv::Point2d half(size.width / 2.0, size.height / 2.0);
      auto push = [&](cv::Point2d from, cv::Point2d step) {
        double lo = 0, hi = 1;
        for (int it = 0; it < 16; ++it) {
          const double mid = 0.5 * (lo + hi);
          (fits(pose_at(from + mid * step)) ? lo : hi) = mid;
        }
        return from + lo * step;
      };
      const cv::Point2d reach(dir.x * half.x, dir.y * half.y);
      if (!corner) {
        target = push(target, reach);
      } else {
        const cv::Point2d img_corner = centre + reach;
        const double base = std::atan2(reach.y, reach.x);
        double best_gap = std::numeric_limits<double>::infinity();
        cv::Point2d best = target;
        for (int f = -6; f <= 6; ++f) {
          const double a = base + f * 6.0 * kDeg;
          const cv::Point2d cand = push(target, cv::norm(reach) * cv::Point2d(std::cos(a), std::sin(a)));
          probe.pose = pose_at(cand);
          double gap = std::numeric_limits<double>::infinity();
          for (const cv::Point2d& c : board_truth(probe).corners_px) gap = std::min(gap, cv::norm(c - img_corner));
          if (gap < best_gap) best_gap = gap, best = cand;
        }
        target = best;
      }
    }
    poses.push_back(pose_at(target));
  }
  return poses;
}

}  // namespace sphered::sim
