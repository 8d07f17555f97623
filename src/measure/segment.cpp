#include "measure/segment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <random>
#include <utility>

#include <opencv2/imgproc.hpp>

namespace sphered {

const char* to_string(Polarity p) { return enum_name(kPolarityNames, p); }

const char* to_string(EdgeSearch e) {
  switch (e) {
    case EdgeSearch::automatic: return "auto";
    case EdgeSearch::off: return "off";
    case EdgeSearch::always: return "always";
  }
  return "?";
}

bool in_search_region(const SegmentParams& p, cv::Point2d c) {
  if (p.search_rects.empty() && p.search_mask.empty()) return true;
  const cv::Point q(static_cast<int>(std::lround(c.x)), static_cast<int>(std::lround(c.y)));
  for (const cv::Rect& r : p.search_rects)
    if (r.contains(q)) return true;
  return !p.search_mask.empty() && q.x >= 0 && q.y >= 0 && q.x < p.search_mask.cols && q.y < p.search_mask.rows &&
         p.search_mask.at<std::uint8_t>(q) != 0;
}

namespace {

std::string fixed1(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

// Why a candidate of image radius r (known to +-tol px) cannot be the sphere,
// or "" when it can (or no range is configured).
std::string radius_reason(const SegmentParams& p, double r, double tol) {
  if (!(p.expected_max_radius_px > 0)) return {};
  if (r + tol >= p.expected_min_radius_px && r - tol <= p.expected_max_radius_px) return {};
  return "image radius " + fixed1(r) + " px outside [" + fixed1(p.expected_min_radius_px) + ", " +
         fixed1(p.expected_max_radius_px) + "] px, the radius a sphere of sphere.radius_mm within " +
         "sphere.expected_range_mm projects to";
}

// The frame decimated d x by area averaging (d = 1: the frame itself).
cv::Mat decimate(const cv::Mat& gray, int d) {
  cv::Mat small;
  if (d == 1) {
    small = gray;
  } else if ((d & (d - 1)) == 0) {
    // Powers of two as repeated 2x area averages: OpenCV has a vectorised path
    // for exactly 2x (0.4 ms for 4x on 5 MP against 1.7 ms for one 4x resize),
    // and the mean of 2x2 means is the 4x4 mean (up to rounding).
    small = gray;
    for (int k = d; k > 1; k /= 2) {
      cv::Mat half;
      cv::resize(small, half, cv::Size(small.cols / 2, small.rows / 2), 0, 0, cv::INTER_AREA);
      small = half;
    }
    if (small.cols != gray.cols / d || small.rows != gray.rows / d)
      small = small(cv::Rect(0, 0, gray.cols / d, gray.rows / d));
  } else {
    cv::resize(gray, small, cv::Size(gray.cols / d, gray.rows / d), 0, 0, cv::INTER_AREA);
  }
  return small;
}

// Median of a small sample (nth_element on a scratch copy).
double median_of(std::vector<std::uint8_t>& v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Local grey levels of a blob from a full-resolution ROI: the background is the
// median of the ROI's outer ring (outside the blob by construction of the ROI),
// the sphere level the median of a disc of half the rough radius around the
// centre. Cheap: a few hundred samples, not every pixel.
void estimate_levels(const cv::Mat& gray, Blob& b, double level_fraction) {
  std::vector<std::uint8_t> out, in;
  const cv::Rect r = b.roi;
  const int step = std::max(1, std::min(r.width, r.height) / 64);
  for (int x = r.x; x < r.x + r.width; x += step) {
    out.push_back(gray.at<std::uint8_t>(r.y, x));
    out.push_back(gray.at<std::uint8_t>(r.y + r.height - 1, x));
  }
  for (int y = r.y; y < r.y + r.height; y += step) {
    out.push_back(gray.at<std::uint8_t>(y, r.x));
    out.push_back(gray.at<std::uint8_t>(y, r.x + r.width - 1));
  }
  const double rin = 0.5 * b.radius_px;
  const int istep = std::max(1, static_cast<int>(rin / 12));
  for (double dy = -rin; dy <= rin; dy += istep) {
    for (double dx = -rin; dx <= rin; dx += istep) {
      if (dx * dx + dy * dy > rin * rin) continue;
      const int x = static_cast<int>(std::lround(b.center_px.x + dx));
      const int y = static_cast<int>(std::lround(b.center_px.y + dy));
      if (x >= 0 && y >= 0 && x < gray.cols && y < gray.rows) in.push_back(gray.at<std::uint8_t>(y, x));
    }
  }
  b.level_out = median_of(out);
  b.level_in = median_of(in);
  b.threshold = b.level_out + level_fraction * (b.level_in - b.level_out);
}

cv::Rect padded_roi(cv::Point2d c, double radius, double pad, cv::Size size) {
  const double half = radius + pad;
  cv::Rect r(static_cast<int>(std::floor(c.x - half)), static_cast<int>(std::floor(c.y - half)),
             static_cast<int>(std::ceil(2 * half)) + 1, static_cast<int>(std::ceil(2 * half)) + 1);
  return r & cv::Rect(0, 0, size.width, size.height);
}

// Margin around a blob: enough for the boundary band, the 9x9 Zernike window,
// blur and the background ring used for levels.
double roi_pad(double radius) { return 12.0 + 0.08 * radius; }

bool touches_border(const cv::Rect& tight, cv::Size size, int margin) {
  return tight.x < margin || tight.y < margin || tight.x + tight.width > size.width - margin ||
         tight.y + tight.height > size.height - margin;
}

}  // namespace

std::vector<Blob> segment_frame(const cv::Mat& gray, const SegmentParams& p) {
  std::vector<Blob> blobs;
  if (gray.empty() || gray.type() != CV_8UC1) return blobs;
  const int d = std::max(1, p.decimation);
  const cv::Mat small = decimate(gray, d);

  cv::Mat mask;
  double t = p.threshold;
  if (t < 0)
    t = cv::threshold(small, mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  else
    cv::threshold(small, mask, t, 255, cv::THRESH_BINARY);
  bool bright = true;
  if (p.polarity == Polarity::dark)
    bright = false;
  else if (p.polarity == Polarity::automatic)
    bright = cv::countNonZero(mask) * 2 < static_cast<int>(mask.total());
  if (!bright) cv::bitwise_not(mask, mask);
  // A median pass removes isolated noise pixels so they do not split or pad blobs.
  cv::medianBlur(mask, mask, 3);

  // Blobs as external contours (8-connected, like 8-connected components):
  // 0.03 ms on the decimated frame against 2 ms for connectedComponentsWithStats.
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  for (const auto& c : contours) {
    const cv::Rect bb = cv::boundingRect(c);
    // Pixel count from the boundary polygon through the pixel centres (Pick's
    // theorem: area + boundary / 2 + 1; holes are not subtracted).
    const double area = cv::contourArea(c) + 0.5 * static_cast<double>(c.size()) + 1;
    const cv::Moments mo = cv::moments(c);
    const cv::Point2d centroid = mo.m00 > 0 ? cv::Point2d(mo.m10 / mo.m00, mo.m01 / mo.m00)
                                            : cv::Point2d(bb.x + 0.5 * (bb.width - 1), bb.y + 0.5 * (bb.height - 1));
    const double radius_small = 0.5 * std::max(bb.width, bb.height);
    const double radius = radius_small * d;
    if (radius < p.min_radius_px || radius > p.max_radius_px) continue;
    const double fill = area / (M_PI * radius_small * radius_small);
    Blob b;
    b.bright = bright;
    b.center_px = {(centroid.x + 0.5) * d - 0.5, (centroid.y + 0.5) * d - 0.5};
    b.radius_px = radius;
    const cv::Rect tight(bb.x * d, bb.y * d, bb.width * d, bb.height * d);
    b.touches_border = touches_border(tight, gray.size(), p.border_margin_px + d);
    // Something spanning the frame and cut by its border is background seen
    // with the wrong polarity (or a lighting failure), never a sphere we could
    // measure. A blob clear of the border is kept however large: a near sphere
    // may fill 90 % of the frame height.
    if (b.touches_border && (tight.width >= gray.cols * 9 / 10 || tight.height >= gray.rows * 9 / 10)) continue;
    if (!in_search_region(p, b.center_px)) continue;
    b.reason = radius_reason(p, radius, d);
    // A blob cut by the border has a low fill; keep it (reported invalid) rather
    // than silently dropping it, but reject genuinely non-round shapes.
    if (!b.touches_border && fill < p.min_fill) continue;
    b.roi = padded_roi(b.center_px, radius, roi_pad(radius) + d, gray.size());
    estimate_levels(gray, b, p.level_fraction);
    blobs.push_back(b);
  }
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.radius_px > b.radius_px; });
  if (static_cast<int>(blobs.size()) > p.max_blobs) blobs.resize(static_cast<std::size_t>(p.max_blobs));
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.center_px.x < b.center_px.x; });
  return blobs;
}

namespace {

// Bilinear sample of an 8-bit image (caller keeps (x, y) inside [0, cols-1] x [0, rows-1]).
inline double bilinear(const cv::Mat& g, double x, double y) {
  const int x0 = std::min(static_cast<int>(x), g.cols - 2), y0 = std::min(static_cast<int>(y), g.rows - 2);
  const double fx = x - x0, fy = y - y0;
  const std::uint8_t* r0 = g.ptr<std::uint8_t>(y0) + x0;
  const std::uint8_t* r1 = r0 + g.step[0];
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

// Circle through three points; false when they are (nearly) collinear.
bool circle_3p(cv::Point2d a, cv::Point2d b, cv::Point2d c, cv::Point2d& centre, double& radius) {
  const double d = 2 * (a.x * (b.y - c.y) + b.x * (c.y - a.y) + c.x * (a.y - b.y));
  if (std::abs(d) < 1e-9) return false;
  const double a2 = a.dot(a), b2 = b.dot(b), c2 = c.dot(c);
  centre = {(a2 * (b.y - c.y) + b2 * (c.y - a.y) + c2 * (a.y - b.y)) / d,
            (a2 * (c.x - b.x) + b2 * (a.x - c.x) + c2 * (b.x - a.x)) / d};
  radius = cv::norm(a - centre);
  return std::isfinite(radius);
}

// Algebraic (Kasa) least-squares circle, relative to a reference point for conditioning.
bool circle_lsq(const std::vector<cv::Point2d>& pts, cv::Point2d& centre, double& radius) {
  if (pts.size() < 3) return false;
  const cv::Point2d o = centre;
  cv::Matx33d A = cv::Matx33d::zeros();
  cv::Vec3d bvec(0, 0, 0);
  for (const cv::Point2d& q : pts) {
    const double x = q.x - o.x, y = q.y - o.y, z = x * x + y * y;
    const cv::Vec3d row(x, y, 1);
    A += row * row.t();
    bvec += z * row;
  }
  cv::Vec3d sol;
  if (!cv::solve(A, bvec, sol, cv::DECOMP_CHOLESKY)) return false;
  centre = {o.x + 0.5 * sol[0], o.y + 0.5 * sol[1]};
  const double r2 = sol[2] + 0.25 * (sol[0] * sol[0] + sol[1] * sol[1]);
  if (!(r2 > 0)) return false;
  radius = std::sqrt(r2);
  return true;
}

// Calls f(start, length) for every maximal run of `value` in a ring of flags
// (index n wraps to 0), in the order of their starts from index 0; none when
// every flag has the same value. f may clear the run it is given.
template <class F>
void for_each_ring_run(const std::vector<char>& flags, bool value, F&& f) {
  const int n = static_cast<int>(flags.size());
  const auto is = [&](int k) { return (flags[static_cast<std::size_t>(k % n)] != 0) == value; };
  for (int k = 0; k < n; ++k) {
    if (!is(k) || is(k - 1 + n)) continue;  // not where a run begins
    int len = 0;
    while (len < n && is(k + len)) ++len;
    f(k, len);
  }
}

}  // namespace

// Half the widest window the edge operator uses up to blur 2 px (15 px).
constexpr double kJunctionPx = 7.5;

bool refine_rim(const cv::Mat& gray, const SegmentParams& p, cv::Point2d c, double r, double w, Blob& b,
                bool from_prior) {
  if (gray.empty() || gray.type() != CV_8UC1 || !(r > 2) || gray.cols < 4 || gray.rows < 4) return false;
  // One ray per ~1.5 px of circumference: dense enough that a rim arc is a run
  // of consecutive rays, few enough to stay far below the Zernike stage's cost.
  const int n = std::clamp(static_cast<int>(2 * M_PI * r / 1.5), 64, 2048);
  const int guard = 7;  // samples beyond the window for the smoothing, the +-3 px levels and the flatness test
  const double t0 = std::max(1.0, r - w) - guard;
  const int len = static_cast<int>(std::ceil(std::min(r + w, r + w) - (t0 + guard))) + 1 + 2 * guard;
  std::vector<double> prof(static_cast<std::size_t>(len)), sm(static_cast<std::size_t>(len));
  // Up to H steps per ray (the strongest local maxima of the derivative): the
  // rim need not be the strongest step in the window (a sharp wall panel
  // behind a blurred, limb-darkened rim); the model below picks among them.
  constexpr int H = 3;
  struct Step {
    cv::Point2d pt;
    double contrast = 0, in = 0, out = 0;  // contrast > 0: inside brighter
    bool flat = true;                      // background flat just outside
    int ray = 0;
  };
  std::vector<Step> steps;
  steps.reserve(static_cast<std::size_t>(n * H));
  std::vector<std::pair<double, int>> peaks;
  const double xmax = gray.cols - 1.001, ymax = gray.rows - 1.001;
  for (int k = 0; k < n; ++k) {
    const double phi = 2 * M_PI * k / n, ux = std::cos(phi), uy = std::sin(phi);
    bool inside = true;
    for (int j = 0; j < len && inside; ++j) {
      const double t = t0 + j, x = c.x + t * ux, y = c.y + t * uy;
      if (x < 0 || y < 0 || x > xmax || y > ymax)
        inside = false;
      else
        prof[static_cast<std::size_t>(j)] = bilinear(gray, x, y);
    }
    if (!inside) continue;  // the rim leaves the frame here: no evidence either way
    for (int j = 1; j + 1 < len; ++j)
      sm[static_cast<std::size_t>(j)] = 0.25 * (prof[j - 1] + 2 * prof[j] + prof[j + 1]);
    peaks.clear();
    for (int j = guard; j < len - guard; ++j) {
      const double dv = std::abs(sm[j + 1] - sm[j - 1]);
      if (dv >= std::abs(sm[j] - sm[j - 2]) && dv > std::abs(sm[j + 2] - sm[j])) peaks.emplace_back(dv, j);
    }
    std::sort(peaks.begin(), peaks.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
    if (peaks.size() > H) peaks.resize(H);
    for (const auto& [dv, best] : peaks) {
      const double dm = std::abs(sm[best] - sm[best - 2]), dp = std::abs(sm[best + 2] - sm[best]);
      const double den = dm - 2 * dv + dp;
      const double off = std::abs(den) > 1e-12 ? std::clamp(0.5 * (dm - dp) / den, -0.5, 0.5) : 0.0;
      const double t = t0 + best + off;
      Step st;
      st.pt = {c.x + t * ux, c.y + t * uy};
      st.in = sm[best - 3];
      st.out = sm[best + 3];
      st.contrast = st.in - st.out;
      // The edge operator's step model needs the background flat across its
      // window (9 x 9): a brick joint or a floor line 3-6 px outside the rim
      // moves the sub-pixel edge, so such rays are no rim evidence.
      st.flat = std::abs(sm[best + 3] - sm[best + 6]) < 0.2 * std::abs(st.contrast) + 3;
      st.ray = k;
      steps.push_back(st);
    }
  }
  // The sphere's polarity: forced, or the sign that carries more rim contrast.
  double pos = 0, neg = 0;
  for (const Step& st : steps)
    if (std::abs(st.contrast) >= p.edge_min_contrast) (st.contrast > 0 ? pos : neg) += std::abs(st.contrast);
  if (pos == 0 && neg == 0) return false;
  const bool bright = p.polarity == Polarity::bright ? true : p.polarity == Polarity::dark ? false : pos >= neg;
  std::vector<int> cand;
  for (int i = 0; i < static_cast<int>(steps.size()); ++i)
    if ((bright ? steps[i].contrast : -steps[i].contrast) >= p.edge_min_contrast) cand.push_back(i);
  if (cand.size() < 8) return false;
  const auto P = [&](int i) { return steps[static_cast<std::size_t>(i)].pt; };

  // RANSAC circle through the candidate rim points (fixed seed: same frame,
  // same answer), then least squares on its inliers.
  const double tol = 1.5 + 0.01 * r;
  cv::Point2d best_c = c;
  double best_r = r;
  if (!from_prior) {
    std::mt19937 rng(12345);
    std::uniform_int_distribution<std::size_t> pick(0, cand.size() - 1);
    std::size_t best_in = 0;
    for (int it = 0; it < 200; ++it) {
      cv::Point2d cc;
      double rr = 0;
      const std::size_t i0 = pick(rng), i1 = pick(rng), i2 = pick(rng);
      if (i0 == i1 || i1 == i2 || i0 == i2) continue;
      if (!circle_3p(P(cand[i0]), P(cand[i1]), P(cand[i2]), cc, rr)) continue;
      if (rr < 0.7 * r || rr > 1.4 * r || cv::norm(cc - c) > 0.3 * r + w) continue;
      std::size_t in = 0;
      for (int i : cand) in += std::abs(cv::norm(P(i) - cc) - rr) < tol;
      if (in > best_in) {
        best_in = in;
        best_c = cc;
        best_r = rr;
      }
    }
    if (best_in < 8) return false;
  }
  // Least squares on the inliers; from last frame's rim the first rounds take
  // the motion since then (up to the search window) into the tolerance.
  std::vector<cv::Point2d> ip;
  const double tols[] = {from_prior ? std::max(tol, 0.5 * w) : tol, from_prior ? 2 * tol : tol, tol};
  for (double t : tols) {
    ip.clear();
    for (int i : cand)
      if (std::abs(cv::norm(P(i) - best_c) - best_r) < t) ip.push_back(P(i));
    cv::Point2d cc = best_c;
    double rr = best_r;
    if (!circle_lsq(ip, cc, rr)) {
      if (from_prior) return false;
      break;
    }
    best_c = cc;
    best_r = rr;
  }
  std::vector<char> cin(steps.size(), 0);
  for (int i : cand) cin[static_cast<std::size_t>(i)] = std::abs(cv::norm(P(i) - best_c) - best_r) < tol;
  // Lens distortion, perspective and a target that is round only to ~1 % make
  // the silhouette an ellipse that a circle's tolerance may miss on one side:
  // fit one to the circle's inliers, re-select the rim points close to it, and
  // grow that way (the set only grows while the fit stays near the circle).
  cv::RotatedRect ell(cv::Point2f(static_cast<float>(best_c.x), static_cast<float>(best_c.y)),
                      cv::Size2f(static_cast<float>(2 * best_r), static_cast<float>(2 * best_r)), 0);
  double angle = 0, ecx = best_c.x, ecy = best_c.y, ax = best_r, ay = best_r, ca = 1, sa = 0;
  const auto ellipse_dist = [&](cv::Point2d q) {
    const double dx = q.x - ecx, dy = q.y - ecy;
    const double u = (dx * ca + dy * sa) / ax, v = (-dx * sa + dy * ca) / ay;
    return (std::sqrt(u * u + v * v) - 1) * 0.5 * (ax + ay);
  };
  std::vector<cv::Point2f> f;
  for (int round = 0; round < 3; ++round) {
    f.clear();
    for (int i : cand)
      if (cin[static_cast<std::size_t>(i)]) f.emplace_back(static_cast<float>(P(i).x), static_cast<float>(P(i).y));
    if (f.size() < 12) break;
    const cv::RotatedRect e = cv::fitEllipseAMS(f);
    const double ew = e.size.width, eh = e.size.height;
    const double ea = 0.5 * std::max(ew, eh), eb = 0.5 * std::min(ew, eh);
    if (!(std::isfinite(ea) && ea < 1.25 * best_r && eb > 0.8 * best_r &&
          cv::norm(cv::Point2d(static_cast<double>(e.center.x), static_cast<double>(e.center.y)) - best_c) <
              0.1 * best_r + 2))
      break;
    ell = e;
    angle = ell.angle;
    ecx = ell.center.x;
    ecy = ell.center.y;
    ca = std::cos(angle * M_PI / 180);
    sa = std::sin(angle * M_PI / 180);
    ax = 0.5 * static_cast<double>(ell.size.width);
    ay = 0.5 * static_cast<double>(ell.size.height);
    const std::size_t before = f.size();
    std::size_t after = 0;
    for (int i : cand) {
      cin[static_cast<std::size_t>(i)] = std::abs(ellipse_dist(P(i))) < tol;
      after += cin[static_cast<std::size_t>(i)] != 0;
    }
    if (after <= before) break;
  }
  // Per ray the step closest to the model, if within the tolerance.
  std::vector<char> inlier(static_cast<std::size_t>(n), 0);
  std::vector<double> best_dist(static_cast<std::size_t>(n), tol);
  std::vector<int> chosen(static_cast<std::size_t>(n), -1);
  for (int i : cand) {
    const double dist = std::abs(ellipse_dist(P(i)));
    const int k = steps[static_cast<std::size_t>(i)].ray;
    if (dist < best_dist[static_cast<std::size_t>(k)]) {
      best_dist[static_cast<std::size_t>(k)] = dist;
      chosen[static_cast<std::size_t>(k)] = i;
      inlier[static_cast<std::size_t>(k)] = steps[static_cast<std::size_t>(i)].flat;
    }
  }
  // Weak rim: where the background's grey nears the sphere's (the floor behind
  // a shaded lower half, a same-grey wall) the step fades into a ramp that the
  // edge operator's step model misplaces. Rays with less than a quarter of the
  // rim's median contrast are not used.
  {
    std::vector<double> cs;
    for (int k = 0; k < n; ++k)
      if (inlier[static_cast<std::size_t>(k)])
        cs.push_back(std::abs(steps[static_cast<std::size_t>(chosen[static_cast<std::size_t>(k)])].contrast));
    if (!cs.empty()) {
      std::nth_element(cs.begin(), cs.begin() + static_cast<std::ptrdiff_t>(cs.size() / 2), cs.end());
      const double floor_c = 0.25 * cs[cs.size() / 2];
      for (int k = 0; k < n; ++k)
        if (inlier[static_cast<std::size_t>(k)] &&
            std::abs(steps[static_cast<std::size_t>(chosen[static_cast<std::size_t>(k)])].contrast) < floor_c)
          inlier[static_cast<std::size_t>(k)] = 0;
    }
  }
  // Isolated rays that happen to sit on the circle (a support's edge crossing
  // it, texture) are not rim arcs: runs shorter than ~1 % of the circumference go.
  const int min_run = std::max(3, n / 100);
  for_each_ring_run(inlier, true, [&](int k, int run) {
    if (run < min_run)
      for (int q = 0; q < run; ++q) inlier[(k + q) % n] = 0;
  });
  // The junctions: where the rim's usable arc ends at the part without
  // contrast (the floor behind the shaded half, the seat), the edge
  // operator's window still holds that part's own edge for half its width,
  // and the edge points there are pulled inward (0.3-0.5 px at blur 2 px in
  // the cluttered cell, which moved the size and centre together). As on an
  // occluded sphere's free arc, they are left out: kJunctionPx of arc at
  // both ends of the largest gap, when it is a gap of the rim (>= 1 % of it).
  {
    int gap_len = 0, gap_start = -1;
    for_each_ring_run(inlier, false, [&](int k, int run) {
      if (run > gap_len) gap_len = run, gap_start = k;
    });
    if (gap_start >= 0 && gap_len >= std::max(1, n / 100)) {
      const int m = static_cast<int>(std::lround(kJunctionPx / (2 * M_PI * r / n)));
      for (int d = 1; d <= m; ++d) {
        inlier[(gap_start - d + n) % n] = 0;
        inlier[(gap_start + gap_len - 1 + d) % n] = 0;
      }
    }
  }
  int rim = 0;
  std::vector<std::uint8_t> vin, vout;
  for (int k = 0; k < n; ++k) {
    if (!inlier[k]) continue;
    ++rim;
    const Step& st = steps[static_cast<std::size_t>(chosen[static_cast<std::size_t>(k)])];
    vin.push_back(static_cast<std::uint8_t>(std::clamp(st.in, 0.0, 255.0)));
    vout.push_back(static_cast<std::uint8_t>(std::clamp(st.out, 0.0, 255.0)));
  }
  if (rim == 0) return false;

  b.from_edges = true;
  b.rim_fraction = static_cast<double>(rim) / n;
  b.bright = bright;
  b.center_px = {ecx, ecy};
  b.radius_px = std::max(ax, ay);
  b.level_in = median_of(vin);
  b.level_out = median_of(vout);
  b.threshold = b.level_out + p.level_fraction * (b.level_in - b.level_out);
  b.roi = padded_roi(b.center_px, b.radius_px, roi_pad(b.radius_px) + 2, gray.size());
  const cv::Rect tight(static_cast<int>(std::floor(b.center_px.x - b.radius_px)),
                       static_cast<int>(std::floor(b.center_px.y - b.radius_px)),
                       static_cast<int>(std::ceil(2 * b.radius_px)) + 1,
                       static_cast<int>(std::ceil(2 * b.radius_px)) + 1);
  b.touches_border = touches_border(tight, gray.size(), p.border_margin_px);
  // A partial rim: the wide profile fit would pool whatever lies around the
  // missing arcs (the support, the shadow), so the look is fixed to flat.
  if (b.rim_fraction < 0.95) b.shaded = 0;
  // The band's contour: the ellipse at ~1 px steps over the arcs whose ray
  // found the rim (the ray of a point is the one through it from c).
  b.contour.clear();
  const int m = std::max(16, static_cast<int>(std::ceil(2 * M_PI * b.radius_px)));
  cv::Point last(-1, -1);
  for (int i = 0; i < m; ++i) {
    const double psi = 2 * M_PI * i / m;
    const double ex = ax * std::cos(psi), ey = ay * std::sin(psi);
    const cv::Point2d q(ecx + ex * ca - ey * sa, ecy + ex * sa + ey * ca);
    double phi = std::atan2(q.y - c.y, q.x - c.x);
    if (phi < 0) phi += 2 * M_PI;
    const int k = static_cast<int>(std::lround(phi * n / (2 * M_PI))) % n;
    if (!inlier[k]) continue;
    const cv::Point qi(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
    if (qi != last) b.contour.push_back(qi);
    last = qi;
  }
  b.reason.clear();
  if (b.rim_fraction < p.min_rim_fraction)
    b.reason = "too little usable rim: " + fixed1(100 * b.rim_fraction) +
               " % of the circumference has a sphere edge (" + "segmentation.min_rim_fraction " +
               fixed1(100 * p.min_rim_fraction) + " %)";
  return true;
}

std::vector<Blob> segment_edges(const cv::Mat& gray, const SegmentParams& p) {
  std::vector<Blob> blobs;
  if (gray.empty() || gray.type() != CV_8UC1) return blobs;
  // The radii to look for: the expected range when configured (it has its
  // margins), else from 16 x segmentation.decimation up (smaller spheres are
  // the fast path's, or need the range): the Hough's cost grows with the span
  // of radii and shrinks with the decimation.
  double lo = p.min_radius_px, hi = std::min(p.max_radius_px, 0.5 * std::min(gray.cols, gray.rows));
  if (p.expected_max_radius_px > 0) {
    lo = std::max(lo, p.expected_min_radius_px);
    hi = std::min(hi, p.expected_max_radius_px);
  } else {
    lo = std::max(lo, 16.0 * std::max(1, p.decimation));
  }
  if (hi < lo) return blobs;
  // Bands of radii 1:3, each on the frame decimated as far as its smallest
  // radius allows: the gradient Hough finds a partial rim reliably down to
  // ~16 px of radius on the small frame (13 px lost a 54 px ball on a brick
  // wall in 2 of 3 noise seeds).
  struct Found {
    cv::Point2d c;
    double r;
    int d;
  };
  std::vector<Found> found;
  std::map<int, cv::Mat> pyramid;
  for (double b0 = lo; b0 <= hi; b0 *= 3) {
    const double b1 = std::min(hi, 3 * b0);
    int d = 1;
    while (d < 16 && b0 / (2 * d) >= 16) d *= 2;
    cv::Mat& small = pyramid[d];
    if (small.empty()) small = decimate(gray, d);
    cv::Rect area(0, 0, small.cols, small.rows);
    if (!p.search_rects.empty() && p.search_mask.empty()) {
      cv::Rect u;
      for (const cv::Rect& r : p.search_rects) u |= r;
      // Circles centred in the ROI may reach past it by their radius.
      const int pad = static_cast<int>(std::ceil(b1 / d)) + 2;
      area = cv::Rect(u.x / d - pad, u.y / d - pad, u.width / d + 2 * pad, u.height / d + 2 * pad) & area;
    }
    if (area.width >= 8 && area.height >= 8) {
      std::vector<cv::Vec3f> circles;
      const int rs_min = std::max(3, static_cast<int>(std::floor(b0 / d)));
      const int rs_max = std::max(rs_min + 1, static_cast<int>(std::ceil(b1 / d)) + 1);
      // HOUGH_GRADIENT_ALT: Scharr-gradient Canny (high threshold 150), circles
      // whose edge pixels close to a "perfectness" of 0.7; no accumulator
      // threshold to tune against the scene's contrast. 0.8 gave no circle
      // for a sphere near the frame's corner (its image ~15 % longer
      // radially); the rim refinement below decides what a circle is.
      cv::HoughCircles(small(area), circles, cv::HOUGH_GRADIENT_ALT, 1.5, rs_min, 150, 0.7, rs_min, rs_max);
      for (const cv::Vec3f& ci : circles)
        found.push_back({{(static_cast<double>(ci[0]) + area.x + 0.5) * d - 0.5,
                          (static_cast<double>(ci[1]) + area.y + 0.5) * d - 0.5},
                         static_cast<double>(ci[2]) * d,
                         d});
    }
    if (b1 >= hi) break;
  }
  for (const Found& fc : found) {
    if (!in_search_region(p, fc.c)) continue;
    Blob b;
    if (!refine_rim(gray, p, fc.c, fc.r, 2.0 * fc.d + 4 + 0.05 * fc.r, b)) continue;
    if (b.reason.empty()) b.reason = radius_reason(p, b.radius_px, 1.0);
    // Two circles of one sphere (its rim, and its rim with the seat's shadow
    // or a ring of bricks) refine to overlapping rims: the one with more rim
    // evidence stands for the sphere, whichever the Hough listed first (the
    // first once hid a sphere whose second circle held 54 % of its rim).
    const auto better = [](const Blob& x, const Blob& y) {
      if (x.reason.empty() != y.reason.empty()) return x.reason.empty();
      return x.rim_fraction > y.rim_fraction;
    };
    Blob* dup = nullptr;
    for (Blob& o : blobs)
      if (cv::norm(o.center_px - b.center_px) < 0.3 * std::max(o.radius_px, b.radius_px) &&
          std::abs(o.radius_px - b.radius_px) < 0.3 * std::max(o.radius_px, b.radius_px))
        dup = &o;
    if (dup) {
      if (better(b, *dup)) *dup = std::move(b);
      continue;
    }
    blobs.push_back(std::move(b));
    if (static_cast<int>(blobs.size()) >= p.max_blobs) break;
  }
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.center_px.x < b.center_px.x; });
  return blobs;
}

bool may_hold_impulses(const cv::Mat& gray_region) {
  double lo = 0, hi = 0;
  cv::minMaxLoc(gray_region, &lo, &hi);
  return lo == 0 || hi == 255;
}

namespace {

// The external contour of the blob inside its ROI at the blob's own threshold:
// the one enclosing the rough centre, else the largest. Offsets to full image.
bool blob_contour(const cv::Mat& gray, const Blob& blob, std::vector<cv::Point>& contour, SegmentScratch& scratch) {
  // A 3x3 median first where there can be impulses: salt and pepper (up to
  // ~20 %) would otherwise glue stray pixels to the contour and fray the band.
  cv::Mat& bin = scratch.bin;
  const cv::Mat roi = gray(blob.roi);
  const bool impulses = may_hold_impulses(roi);
  if (impulses) cv::medianBlur(roi, bin, 3);
  cv::threshold(impulses ? bin : roi, bin, blob.threshold, 255,
                blob.bright ? cv::THRESH_BINARY : cv::THRESH_BINARY_INV);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, blob.roi.tl());
  const cv::Point2f c(static_cast<float>(blob.center_px.x), static_cast<float>(blob.center_px.y));
  int best = -1;
  double best_area = 0;
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    const double area = cv::contourArea(contours[static_cast<std::size_t>(i)]);
    const bool encloses = cv::pointPolygonTest(contours[static_cast<std::size_t>(i)], c, false) >= 0;
    const double score = area + (encloses ? 1e12 : 0);
    if (score > best_area) {
      best_area = score;
      best = i;
    }
  }
  if (best < 0) return false;
  contour = std::move(contours[static_cast<std::size_t>(best)]);
  return true;
}

}  // namespace

std::vector<Blob> segment_tracked(const cv::Mat& gray, const SegmentParams& p, std::span<const Blob> prior) {
  SegmentScratch scratch;
  return segment_tracked(gray, p, prior, scratch);
}

std::vector<Blob> segment_tracked(const cv::Mat& gray, const SegmentParams& p, std::span<const Blob> prior,
                                  SegmentScratch& scratch) {
  std::vector<Blob> out;
  if (gray.empty() || gray.type() != CV_8UC1) return out;
  std::vector<cv::Point> contour;
  for (const Blob& old : prior) {
    Blob b = old;
    if (old.from_edges) {
      // Re-found the way it was found: along rays around last frame's rim
      // (a threshold contour would merge the sphere with its support).
      if (!refine_rim(gray, p, old.center_px, old.radius_px, 0.1 * old.radius_px + 6, b, true) || !b.reason.empty())
        return {};
      if (std::abs(b.radius_px - old.radius_px) > 0.2 * old.radius_px + 2) return {};
      if (old.shaded >= 0) b.shaded = old.shaded;
      out.push_back(std::move(b));
      continue;
    }
    // Search a generous window: the sphere may have moved since the last frame.
    b.roi = padded_roi(old.center_px, old.radius_px, roi_pad(old.radius_px) + 0.25 * old.radius_px + 8, gray.size());
    if (b.roi.width < 8 || b.roi.height < 8) return {};
    if (!blob_contour(gray, b, contour, scratch)) return {};
    const cv::Moments m = cv::moments(contour);
    if (m.m00 <= 0) return {};
    const cv::Rect tight = cv::boundingRect(contour);
    b.center_px = {m.m10 / m.m00, m.m01 / m.m00};
    b.radius_px = 0.5 * std::max(tight.width, tight.height);
    const double fill = m.m00 / (M_PI * b.radius_px * b.radius_px);
    if (b.radius_px < p.min_radius_px || b.radius_px > p.max_radius_px) return {};
    // Lost, changed shape, or merged with something: let the cold search decide.
    if (std::abs(b.radius_px - old.radius_px) > 0.2 * old.radius_px + 2 || fill < p.min_fill) return {};
    b.touches_border = touches_border(tight, gray.size(), p.border_margin_px);
    b.roi = padded_roi(b.center_px, b.radius_px, roi_pad(b.radius_px), gray.size());
    estimate_levels(gray, b, p.level_fraction);
    b.contour = std::move(contour);  // blob_contour() refills it for the next blob
    out.push_back(std::move(b));
  }
  return out;
}

void boundary_band(const cv::Mat& gray, const Blob& blob, int half_width_px, std::vector<cv::Point>& out) {
  SegmentScratch scratch;
  boundary_band(gray, blob, half_width_px, out, scratch);
}

void boundary_band(const cv::Mat& gray, const Blob& blob, int half_width_px, std::vector<cv::Point>& out,
                   SegmentScratch& scratch) {
  out.clear();
  std::vector<cv::Point>& contour = scratch.contour;
  if (blob.roi.empty() || !blob_contour(gray, blob, contour, scratch)) return;
  band_from_contour(contour, blob.roi, half_width_px, out, scratch);
}

void band_from_contour(std::span<const cv::Point> contour, const cv::Rect& roi, int half_width_px,
                       std::vector<cv::Point>& out) {
  SegmentScratch scratch;
  band_from_contour(contour, roi, half_width_px, out, scratch);
}

void band_from_contour(std::span<const cv::Point> contour, const cv::Rect& roi, int half_width_px,
                       std::vector<cv::Point>& out, SegmentScratch& scratch) {
  out.clear();
  if (roi.empty() || contour.empty()) return;
  // Every pixel within h - 1/2 px of a contour pixel, each once, in raster
  // order. The contour runs along the inner boundary pixels, so this reaches
  // about h pixels either side of the threshold crossing (as a polyline of
  // width 2h - 1 would, at a fraction of the cost: a disc stamp per contour
  // pixel into a ROI mask, then one scan of the rows it touched).
  cv::Mat& mask = scratch.mask;
  mask.create(roi.size(), CV_8UC1);
  mask.setTo(0);
  const double rad = half_width_px - 0.5;
  const int ri = static_cast<int>(std::floor(rad));
  std::vector<cv::Point>& disc = scratch.disc;
  disc.clear();
  for (int dy = -ri; dy <= ri; ++dy)
    for (int dx = -ri; dx <= ri; ++dx)
      if (dx * dx + dy * dy <= rad * rad) disc.emplace_back(dx, dy);
  int x0 = mask.cols, x1 = -1, y0 = mask.rows, y1 = -1;
  std::uint8_t* base = mask.data;
  const auto step = static_cast<std::ptrdiff_t>(mask.step[0]);
  for (const cv::Point& q : contour) {
    const int cx = q.x - roi.x, cy = q.y - roi.y;
    x0 = std::min(x0, cx - ri);
    x1 = std::max(x1, cx + ri);
    y0 = std::min(y0, cy - ri);
    y1 = std::max(y1, cy + ri);
    if (cx >= ri && cy >= ri && cx + ri < mask.cols && cy + ri < mask.rows) {
      std::uint8_t* c = base + cy * step + cx;
      for (const cv::Point& d : disc) c[d.y * step + d.x] = 1;
      continue;
    }
    for (const cv::Point& d : disc) {
      const int x = cx + d.x, y = cy + d.y;
      if (x >= 0 && y >= 0 && x < mask.cols && y < mask.rows) base[y * step + x] = 1;
    }
  }
  x0 = std::max(x0, 0);
  x1 = std::min(x1, mask.cols - 1);
  y0 = std::max(y0, 0);
  y1 = std::min(y1, mask.rows - 1);
  out.reserve(contour.size() * static_cast<std::size_t>(2 * half_width_px + 1));
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* row = mask.ptr<std::uint8_t>(y);
    int x = x0;
    // Most of a row is empty: skip it 8 bytes at a time.
    for (; x + 8 <= x1 + 1; x += 8) {
      std::uint64_t word;
      std::memcpy(&word, row + x, sizeof word);
      if (!word) continue;
      for (int k = 0; k < 8; ++k)
        if (row[x + k]) out.emplace_back(x + k + roi.x, y + roi.y);
    }
    for (; x <= x1; ++x)
      if (row[x]) out.emplace_back(x + roi.x, y + roi.y);
  }
}

void thin_band(std::vector<cv::Point>& band, int max_candidates) {
  if (max_candidates <= 0 || static_cast<int>(band.size()) <= max_candidates) return;
  // Checkerboard keeps every normal sampled at 2 px steps in both axes; the
  // 2x2 lattice (1 in 4) for bands more than twice the limit.
  const bool quarter = static_cast<int>(band.size()) > 2 * max_candidates;
  std::erase_if(band,
                [quarter](const cv::Point& p) { return quarter ? ((p.x | p.y) & 1) != 0 : ((p.x + p.y) & 1) != 0; });
}

}  // namespace sphered
