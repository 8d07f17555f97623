#include "sim/renderer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <type_traits>

#include <opencv2/imgproc.hpp>

namespace sphered::sim {

const char* to_string(Look l) { return enum_name(kLookNames, l); }

std::optional<Look> look_from_string(std::string_view s) { return enum_value(kLookNames, s); }

CameraModel paper_camera() {
  CameraModel c;
  c.fx = 2303.012;
  c.fy = 2303.633;
  c.cx = 1344.870;
  c.cy = 1010.973;
  c.dist = {-0.123, 0.132, -0.000382, -0.000755, 0.027};  // k1, k2, p1, p2, k3
  c.image_size = cv::Size(2592, 1944);
  return c;
}

namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("sim renderer: " + what);
}

void validate_noise(const NoiseSpec& n) {
  require(std::isfinite(n.gaussian_sigma) && n.gaussian_sigma >= 0, "noise.gaussian_sigma must be >= 0");
  require(n.salt_pepper_density >= 0 && n.salt_pepper_density <= 1, "noise.salt_pepper_density must be in [0, 1]");
}

void validate(const SceneSpec& s) {
  require(s.size.width > 0 && s.size.height > 0, "size must be non-empty");
  require(s.supersample >= 1 && s.supersample <= 64, "supersample must be in [1, 64]");
  require(s.camera.fx > 0 && s.camera.fy > 0, "camera fx and fy must be > 0");
  require(!s.camera.image_size || *s.camera.image_size == s.size, "camera.image_size differs from scene size");
  require(std::isfinite(s.blur_sigma_px) && s.blur_sigma_px >= 0, "blur_sigma_px must be >= 0");
  require(s.lambert_ambient >= 0 && s.lambert_ambient <= 1, "lambert_ambient must be in [0, 1]");
  for (const auto& sp : s.spheres)
    require(sp.radius_mm > 0 && std::isfinite(sp.radius_mm) && std::isfinite(sp.center_mm[0]) &&
                std::isfinite(sp.center_mm[1]) && std::isfinite(sp.center_mm[2]),
            "sphere radius must be > 0 and its centre finite");
  validate_noise(s.noise);
  const SceneBackdrop& b = s.backdrop;
  require(b.image.empty() || (b.image.size() == s.size && (b.image.type() == CV_8UC1 || b.image.type() == CV_32FC1)),
          "backdrop.image must be CV_8UC1 or CV_32FC1 of the scene size");
  require(b.occluder_alpha.empty() == b.occluder_image.empty(), "backdrop occluder needs both alpha and image");
  require(b.occluder_alpha.empty() || (b.occluder_alpha.size() == s.size && b.occluder_alpha.type() == CV_32FC1),
          "backdrop.occluder_alpha must be CV_32FC1 of the scene size");
  require(b.occluder_image.empty() || (b.occluder_image.size() == s.size &&
                                       (b.occluder_image.type() == CV_8UC1 || b.occluder_image.type() == CV_32FC1)),
          "backdrop.occluder_image must be CV_8UC1 or CV_32FC1 of the scene size");
  require(b.top_light >= 0 && b.top_light <= 1, "backdrop.top_light must be in [0, 1]");
  const NuisanceSpec& n = s.nuisance;
  require(std::isfinite(n.highlight_level) && n.highlight_level >= 0, "nuisance.highlight_level must be >= 0");
  require(n.highlight_radius > 0 && n.highlight_radius <= 1, "nuisance.highlight_radius must be in (0, 1]");
  require(n.vignetting_corner > 0 && n.vignetting_corner <= 1, "nuisance.vignetting_corner must be in (0, 1]");
  require(std::abs(n.gradient_x) + std::abs(n.gradient_y) < 2, "nuisance.gradient_x/y: |gx| + |gy| must be < 2");
  require(std::isfinite(n.dust_radius_px) && n.dust_radius_px >= 0 && n.dust_radius_px <= 100,
          "nuisance.dust_radius_px must be in [0, 100]");
  for (const auto& o : s.occluders) {
    require(o.polygon.size() >= 3 && std::isfinite(o.level), "occluder needs >= 3 vertices and a finite level");
    for (const auto& p : o.polygon)
      require(std::isfinite(p.x) && std::isfinite(p.y), "occluder vertices must be finite");
    require(s.foreground != s.background, "occluders need foreground != background");
  }
}

// The lens model evaluated forward (normalised -> distorted pixel) with its
// Jacobian, and inverted by Newton's method warm-started from the previous
// pixel. Along a row the linear prediction from the neighbour is already good
// to ~1e-5 px, so one Newton step reaches the 1e-10 px tolerance; this is what
// makes exact per-pixel undistortion of a whole bounding box cheap. Same
// polynomial as CameraModel::distort_normalized, so both agree to rounding.
class Lens {
 public:
  explicit Lens(const CameraModel& c)
      : cam_(c),
        fx_(c.fx),
        fy_(c.fy),
        cx_(c.cx),
        cy_(c.cy),
        k1_(c.dist[0]),
        k2_(c.dist[1]),
        p1_(c.dist[2]),
        p2_(c.dist[3]),
        k3_(c.dist[4]),
        distorted_(c.has_distortion()) {}

  // Pixel centre -> normalised (x, y) and J = d(x, y)/d(pixel), row-major.
  // (x, y) holds the seed on entry; `seeded` false means "no seed, use the pinhole guess".
  void undistort(double px, double py, bool seeded, double& x, double& y, double J[4]) const {
    if (!distorted_) {
      x = (px - cx_) / fx_;
      y = (py - cy_) / fy_;
      J[0] = 1 / fx_, J[1] = 0, J[2] = 0, J[3] = 1 / fy_;
      return;
    }
    if (!seeded) {
      x = (px - cx_) / fx_;
      y = (py - cy_) / fy_;
    }
    double F[4];
    for (int it = 0; it < 30; ++it) {
      double u, v;
      forward(x, y, u, v, F);
      const double ex = u - px, ey = v - py;
      const double det = F[0] * F[3] - F[1] * F[2];
      if (!(std::abs(det) > 1e-300)) break;
      if (ex * ex + ey * ey < 1e-20) {
        J[0] = F[3] / det, J[1] = -F[1] / det, J[2] = -F[2] / det, J[3] = F[0] / det;
        return;
      }
      x -= (F[3] * ex - F[1] * ey) / det;
      y -= (-F[2] * ex + F[0] * ey) / det;
    }
    // Not reached for a lens that is invertible over the frame; the camera
    // model's own (slower, globally started) inversion is the fallback.
    const cv::Point2d n = cam_.undistort_to_normalized({px, py});
    x = n.x, y = n.y;
    double u, v;
    forward(x, y, u, v, F);
    const double det = F[0] * F[3] - F[1] * F[2];
    J[0] = F[3] / det, J[1] = -F[1] / det, J[2] = -F[2] / det, J[3] = F[0] / det;
  }

 private:
  void forward(double x, double y, double& u, double& v, double F[4]) const {
    const double r2 = x * x + y * y;
    const double radial = 1 + r2 * (k1_ + r2 * (k2_ + r2 * k3_));
    const double dradial = k1_ + r2 * (2 * k2_ + 3 * k3_ * r2);  // d radial / d r2
    const double xd = x * radial + 2 * p1_ * x * y + p2_ * (r2 + 2 * x * x);
    const double yd = y * radial + p1_ * (r2 + 2 * y * y) + 2 * p2_ * x * y;
    u = fx_ * xd + cx_;
    v = fy_ * yd + cy_;
    F[0] = fx_ * (radial + 2 * x * x * dradial + 2 * p1_ * y + 6 * p2_ * x);
    F[1] = fx_ * (2 * x * y * dradial + 2 * p1_ * x + 2 * p2_ * y);
    F[2] = fy_ * (2 * x * y * dradial + 2 * p1_ * x + 2 * p2_ * y);
    F[3] = fy_ * (radial + 2 * y * y * dradial + 6 * p1_ * y + 2 * p2_ * x);
  }

  const CameraModel& cam_;
  double fx_, fy_, cx_, cy_, k1_, k2_, p1_, p2_, k3_;
  bool distorted_;
};

// Centre, semi-axes and angle of the ellipse x^T M x = 0 (M symmetric 3x3 in
// homogeneous image coords, interior where x^T M x < 0 after sign fixing).
// Also returns the shape matrix S (ellipse = {c + S^(1/2) w : |w| <= 1}).
struct EllipseShape {
  cv::Point2d c;
  double s00 = 0, s01 = 0, s11 = 0;  // S
  Ellipse e;
};

EllipseShape ellipse_from_conic(const cv::Matx33d& M) {
  const double a = M(0, 0), b = M(0, 1), c = M(1, 1), d = M(0, 2), e = M(1, 2), f = M(2, 2);
  const double det = a * c - b * b;
  EllipseShape r;
  // centre = -A2^-1 (d, e)
  r.c.x = -(c * d - b * e) / det;
  r.c.y = -(a * e - b * d) / det;
  const double k = -(f + d * r.c.x + e * r.c.y);  // (x-c)^T A2 (x-c) = k
  // S = k A2^-1
  r.s00 = k * c / det;
  r.s01 = -k * b / det;
  r.s11 = k * a / det;
  const double m = 0.5 * (r.s00 + r.s11), h = std::hypot(0.5 * (r.s00 - r.s11), r.s01);
  r.e.cx = r.c.x;
  r.e.cy = r.c.y;
  r.e.a = std::sqrt(m + h);
  r.e.b = std::sqrt(std::max(m - h, 0.0));
  double ang = (h > 1e-14 * m) ? 0.5 * std::atan2(2 * r.s01, r.s00 - r.s11) * 180.0 / std::numbers::pi : 0.0;
  if (ang < 0) ang += 180.0;
  if (ang >= 180.0) ang -= 180.0;
  r.e.angle_deg = ang;
  return r;
}

// Boundary point of a shape-matrix ellipse at parameter t.
struct ShapeRoot {
  double l00, l01, l10, l11;  // S^(1/2) = V diag(sqrt(lambda)) (columns: axes)
};
ShapeRoot shape_root(const EllipseShape& s) {
  const double th = s.e.angle_deg * std::numbers::pi / 180.0;
  const double ct = std::cos(th), st = std::sin(th);
  return {ct * s.e.a, -st * s.e.b, st * s.e.a, ct * s.e.b};
}

// The part [lo, hi] of t in [-1/2, 1/2] where a concave quadratic
// At^2 + Bt + C (A < 0) is >= 0. False when that part is empty. A non-concave
// quadratic (only from degenerate input) counts as covered where it is >= 0 at
// the ends, which is exact for a line.
bool covered_interval(double A, double B, double C, double& lo, double& hi) {
  if (!(A < 0)) {
    const double f0 = (A * 0.25 - B * 0.5) + C, f1 = (A * 0.25 + B * 0.5) + C;
    if (f0 < 0 && f1 < 0) return false;
    if (f0 >= 0 && f1 >= 0) {
      lo = -0.5, hi = 0.5;
      return true;
    }
    const double r = (f0 == f1) ? 0.0 : -0.5 + f0 / (f0 - f1);  // linear zero crossing
    if (f0 >= 0)
      lo = -0.5, hi = r;
    else
      lo = r, hi = 0.5;
    return hi > lo;
  }
  const double disc = B * B - 4 * A * C;
  if (!(disc > 0)) return false;
  // Numerically stable roots (no cancellation between -B and sqrt(disc)).
  const double sq = std::sqrt(disc);
  const double qq = -0.5 * (B + std::copysign(sq, B));
  double r1 = qq / A, r2 = (qq != 0) ? C / qq : -r1;
  if (r1 > r2) std::swap(r1, r2);
  lo = std::max(r1, -0.5);
  hi = std::min(r2, 0.5);
  return hi > lo;
}

struct SphereWork {
  cv::Vec3d X;
  double R = 0, s = 0;  // s = |X|^2 - R^2
  double min_b_px = 0;  // smallest silhouette semi-axis, px (classification margin)
  cv::Rect region;      // pixels to visit, clipped to the frame
};

// Silhouette truth; fills work.region / min_b_px when imaged.
SphereTruth sphere_truth(const SceneSpec& scene, const SphereSpec& sp, SphereWork& work) {
  const CameraModel& cam = scene.camera;
  SphereTruth t;
  t.center_mm = sp.center_mm;
  t.radius_mm = sp.radius_mm;
  const cv::Vec3d X = sp.center_mm;
  const double R = sp.radius_mm;
  work.X = X;
  work.R = R;
  work.s = X.dot(X) - R * R;
  work.region = cv::Rect();
  if (!(X[2] > R)) {
    t.imaged = false;
    t.fully_visible = false;
    t.bbox = cv::Rect();
    return t;
  }
  t.projected_center_px = {cam.fx * X[0] / X[2] + cam.cx, cam.fy * X[1] / X[2] + cam.cy};
  t.projected_center_distorted_px = cam.project(X);

  // Tangent cone: x^T Q x <= 0 inside, Q = (|X|^2 - R^2) I - X X^T.
  const cv::Matx33d Q = work.s * cv::Matx33d::eye() - X * X.t();
  const cv::Matx33d Kinv = cam.K().inv();
  const cv::Matx33d Cpx = Kinv.t() * Q * Kinv;
  t.conic_undistorted = Conic{Cpx(0, 0), 2 * Cpx(0, 1), Cpx(1, 1), 2 * Cpx(0, 2), 2 * Cpx(1, 2), Cpx(2, 2)};
  // The ellipse parameters are extracted relative to the principal point
  // (x = x' + c): the same curve, better conditioned than raw pixel coords.
  const cv::Matx33d T(1, 0, cam.cx, 0, 1, cam.cy, 0, 0, 1);
  EllipseShape px = ellipse_from_conic(T.t() * Cpx * T);
  px.e.cx += cam.cx;
  px.e.cy += cam.cy;
  t.ellipse_undistorted = px.e;
  work.min_b_px = px.e.b;

  // Distorted outline: sample the silhouette in normalised coordinates and
  // distort; dense enough that the chord sagitta is < 1e-3 px.
  const EllipseShape n = ellipse_from_conic(Q);
  const ShapeRoot L = shape_root(n);
  const double perimeter_px = 2 * std::numbers::pi * px.e.a;
  const int count = std::clamp(static_cast<int>(std::ceil(perimeter_px * 4)), 256, 1 << 20);
  double minx = 1e300, maxx = -1e300, miny = 1e300, maxy = -1e300;
  for (int i = 0; i < count; ++i) {
    const double th = 2 * std::numbers::pi * i / count;
    const double ct = std::cos(th), st = std::sin(th);
    const cv::Point2d q = cam.distort_normalized({n.c.x + L.l00 * ct + L.l01 * st, n.c.y + L.l10 * ct + L.l11 * st});
    minx = std::min(minx, q.x), maxx = std::max(maxx, q.x);
    miny = std::min(miny, q.y), maxy = std::max(maxy, q.y);
  }
  const cv::Rect frame(0, 0, scene.size.width, scene.size.height);
  // Pixel i spans [i - 0.5, i + 0.5).
  const auto lo = [](double v) { return static_cast<int>(std::floor(std::clamp(v, -1e9, 1e9) + 0.5)); };
  const cv::Rect touched(cv::Point(lo(minx), lo(miny)), cv::Point(lo(maxx) + 1, lo(maxy) + 1));
  t.bbox = touched & frame;
  // One extra pixel all round covers sampling sagitta and rounding.
  work.region = cv::Rect(touched.x - 1, touched.y - 1, touched.width + 2, touched.height + 2) & frame;
  const double m = 3 * scene.blur_sigma_px;
  t.fully_visible =
      minx - m >= -0.5 && miny - m >= -0.5 && maxx + m <= scene.size.width - 0.5 && maxy + m <= scene.size.height - 0.5;
  return t;
}

// Draws one sphere into the contrast tile u (0 = background, 1 = flat
// sphere) whose top-left pixel is `origin` in the frame, composited over what
// is there by pixel coverage.
void draw_sphere(const SceneSpec& scene, const Lens& lens, const SphereWork& w, cv::Mat& u, cv::Point origin) {
  const int S = scene.supersample;
  const bool lambert = scene.look == Look::lambert;
  const double amb = scene.lambert_ambient;
  const double X0 = w.X[0], X1 = w.X[1], X2 = w.X[2], s = w.s, R = w.R;
  // Cone function F(x) = (x.X)^2 - |x|^2 s on x = (nx, ny, 1); F >= 0 inside.
  // Lambert lit from the camera: cos(gamma) at the visible hit point along x
  // simplifies to sqrt(F) / (R |x|).
  const auto shade = [&](double F, double xx) {
    return lambert ? amb + (1 - amb) * std::min(1.0, std::sqrt(F / xx) / R) : 1.0;
  };
  // |signed distance| (first order, px) beyond which a pixel is wholly in or
  // out: half the pixel diagonal plus room for the first-order estimate's
  // error, which grows as the silhouette gets small. Lambert shading goes
  // like sqrt(distance to the limb), so a single centre sample misstates the
  // pixel mean by ~0.2 grey levels next to the limb; it falls as d^-1.5, and
  // integrating the first 3 px keeps it below ~0.03 levels.
  const double margin = std::max(1.0 + 2.0 / std::max(w.min_b_px, 0.25), lambert ? 3.0 : 0.0);
  std::vector<double> offs(static_cast<std::size_t>(S));
  for (int k = 0; k < S; ++k) offs[static_cast<std::size_t>(k)] = (k + 0.5) / S - 0.5;

  for (int y = w.region.y; y < w.region.y + w.region.height; ++y) {
    float* row = u.ptr<float>(y - origin.y) - origin.x;  // indexed by frame x
    double nx = 0, ny = 0, J[4];
    bool seeded = false;
    for (int x = w.region.x; x < w.region.x + w.region.width; ++x) {
      lens.undistort(x, y, seeded, nx, ny, J);
      const double xX = nx * X0 + ny * X1 + X2;
      const double xx = nx * nx + ny * ny + 1;
      const double F = xX * xX - xx * s;
      const double gnx = 2 * (xX * X0 - nx * s), gny = 2 * (xX * X1 - ny * s);
      const double gpx = J[0] * gnx + J[2] * gny, gpy = J[1] * gnx + J[3] * gny;  // J^T grad
      // Signed distance F / |grad F| compared with the margin without a root.
      const double g2 = gpx * gpx + gpy * gpy, lim = margin * margin * g2, F2 = F * std::abs(F);
      // Next pixel's seed: linear prediction one pixel to the right.
      seeded = true;
      const double cnx = nx, cny = ny;
      nx += J[0];
      ny += J[2];
      if (F2 < -lim || xX <= 0) continue;
      float& out = row[x];
      if (F2 > lim) {
        out = static_cast<float>(shade(F, xx));
        continue;
      }
      // Boundary pixel. The undistortion linearised at the pixel centre maps
      // the pixel square into the normalised plane. The square is cut into S
      // lines along the axis closer to the edge normal; along each line the
      // cone function is a concave quadratic, so the covered part of the line
      // is an exact interval. Integrating across the edge exactly leaves only
      // the midpoint rule along the edge, which is exact for a straight edge.
      const bool along_x = std::abs(gpx) >= std::abs(gpy);
      const double dvx = along_x ? J[0] : J[1], dvy = along_x ? J[2] : J[3];  // step along the line
      const double dfx = along_x ? J[1] : J[0], dfy = along_x ? J[3] : J[2];  // step between lines
      const double q = dvx * X0 + dvy * X1;
      const double dd = dvx * dvx + dvy * dvy;
      double cov = 0, val = 0;
      for (int i = 0; i < S; ++i) {
        const double o = offs[static_cast<std::size_t>(i)];
        const double px0 = cnx + dfx * o, py0 = cny + dfy * o;
        const double p = px0 * X0 + py0 * X1 + X2;
        const double pp = px0 * px0 + py0 * py0 + 1;
        const double pd = px0 * dvx + py0 * dvy;
        // F(t) = At^2 + Bt + C for t in [-1/2, 1/2]; A < 0 whenever z > r.
        const double A = q * q - s * dd, B = 2 * (p * q - s * pd), C = p * p - s * pp;
        double lo, hi;
        if (!covered_interval(A, B, C, lo, hi)) continue;
        const double len = hi - lo;
        cov += len;
        if (!lambert) continue;
        double cos_sum = 0;
        for (int k = 0; k < S; ++k) {
          const double t = lo + len * (k + 0.5) / S;
          const double Ft = (A * t + B) * t + C;
          const double xt = px0 + dvx * t, yt = py0 + dvy * t;
          cos_sum += std::sqrt(std::max(Ft, 0.0) / (xt * xt + yt * yt + 1));
        }
        val += len * (amb + (1 - amb) * std::min(1.0, cos_sum / (S * R)));
      }
      if (cov <= 0) continue;
      cov /= S;
      val = lambert ? val / S : cov;
      out = static_cast<float>(static_cast<double>(out) * (1 - cov) + val);
    }
  }
}

int blur_halfwidth(double sigma) { return sigma > 0 ? static_cast<int>(std::ceil(4 * sigma)) : 0; }

// Nuisances drawn into a contrast tile before the PSF (NuisanceSpec): the
// specular highlight (added, in contrast units) and the dust speck
// (composited by its coverage, 8 x 8 samples per pixel).
void draw_highlight(const NuisanceSpec& n, const SphereTruth& t, double contrast, cv::Mat& u, cv::Point origin) {
  if (n.highlight_level <= 0 || contrast == 0) return;
  const double rho = 0.5 * (t.ellipse_undistorted.a + t.ellipse_undistorted.b);
  const double sg = n.highlight_radius * rho;
  const cv::Point2d c = t.projected_center_distorted_px + n.highlight_offset * rho;
  const double amp = n.highlight_level / contrast, reach = 4 * sg;
  const cv::Rect box =
      cv::Rect(cv::Point(static_cast<int>(std::floor(c.x - reach)), static_cast<int>(std::floor(c.y - reach))),
               cv::Point(static_cast<int>(std::ceil(c.x + reach)) + 1, static_cast<int>(std::ceil(c.y + reach)) + 1)) &
      cv::Rect(origin, u.size());
  for (int y = box.y; y < box.y + box.height; ++y) {
    float* row = u.ptr<float>(y - origin.y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      const double r2 = (x - c.x) * (x - c.x) + (y - c.y) * (y - c.y);
      row[x - origin.x] += static_cast<float>(amp * std::exp(-0.5 * r2 / (sg * sg)));
    }
  }
}

// Exact area of the pixel square centred at (x, y) inside a convex polygon:
// the square clipped by each edge's half-plane (Sutherland-Hodgman), then the
// shoelace formula. `ccw` is the polygon's orientation in image coordinates.
double polygon_coverage(const std::vector<cv::Point2d>& poly, bool ccw, double x, double y) {
  std::vector<cv::Point2d> cur = {{x - 0.5, y - 0.5}, {x + 0.5, y - 0.5}, {x + 0.5, y + 0.5}, {x - 0.5, y + 0.5}};
  std::vector<cv::Point2d> next;
  for (std::size_t i = 0; i < poly.size() && !cur.empty(); ++i) {
    const cv::Point2d a = poly[i], b = poly[(i + 1) % poly.size()];
    const auto side = [&](cv::Point2d p) {
      const double c = (b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x);
      return ccw ? c : -c;  // >= 0 inside
    };
    next.clear();
    for (std::size_t k = 0; k < cur.size(); ++k) {
      const cv::Point2d p = cur[k], q = cur[(k + 1) % cur.size()];
      const double sp = side(p), sq = side(q);
      if (sp >= 0) next.push_back(p);
      if ((sp >= 0) != (sq >= 0)) next.push_back(p + (q - p) * (sp / (sp - sq)));
    }
    cur.swap(next);
  }
  double area = 0;
  for (std::size_t k = 0; k < cur.size(); ++k) {
    const cv::Point2d p = cur[k], q = cur[(k + 1) % cur.size()];
    area += p.x * q.y - q.x * p.y;
  }
  return std::clamp(0.5 * std::abs(area), 0.0, 1.0);
}

// Draws an occluder into a tile of the contrast image u (value 0 =
// background, 1 = foreground level): u <- u (1 - cov) + cov * level_u.
void draw_occluder(const Occluder& o, double level_u, cv::Mat& u, cv::Point origin) {
  double signed_area = 0;
  for (std::size_t i = 0; i < o.polygon.size(); ++i) {
    const cv::Point2d p = o.polygon[i], q = o.polygon[(i + 1) % o.polygon.size()];
    signed_area += p.x * q.y - q.x * p.y;
  }
  const bool ccw = signed_area > 0;
  // Signed distance of a pixel centre to each edge line (+ inside): a pixel
  // more than half a diagonal inside every edge is covered, one that far
  // outside any edge is not; only the others are clipped.
  struct Line {
    double nx, ny, c;
  };
  std::vector<Line> lines;
  for (std::size_t i = 0; i < o.polygon.size(); ++i) {
    const cv::Point2d a = o.polygon[i], b = o.polygon[(i + 1) % o.polygon.size()];
    const double len = std::hypot(b.x - a.x, b.y - a.y);
    if (!(len > 0)) continue;
    const double s = ccw ? 1.0 : -1.0;
    const double nx = -s * (b.y - a.y) / len, ny = s * (b.x - a.x) / len;
    lines.push_back({nx, ny, -(nx * a.x + ny * a.y)});
  }
  for (int r = 0; r < u.rows; ++r) {
    float* row = u.ptr<float>(r);
    for (int c = 0; c < u.cols; ++c) {
      const double x = origin.x + c, y = origin.y + r;
      double dmin = 1e300;
      for (const Line& l : lines) dmin = std::min(dmin, l.nx * x + l.ny * y + l.c);
      if (dmin <= -0.7072) continue;
      const double cov = dmin >= 0.7072 ? 1.0 : polygon_coverage(o.polygon, ccw, x, y);
      if (cov <= 0) continue;
      row[c] = static_cast<float>(static_cast<double>(row[c]) * (1 - cov) + cov * level_u);
    }
  }
}

void draw_dust(const NuisanceSpec& n, const CameraModel& cam, const SphereTruth& t, double level_bg, double contrast,
               cv::Mat& u, cv::Point origin) {
  if (n.dust_radius_px <= 0 || contrast == 0) return;
  // The silhouette point at the angle, on the undistorted ellipse, distorted.
  const Ellipse& e = t.ellipse_undistorted;
  const double th = n.dust_angle_deg * std::numbers::pi / 180, phi = e.angle_deg * std::numbers::pi / 180;
  const double ce = std::cos(th - phi), se = std::sin(th - phi);
  const double r = 1 / std::sqrt(ce * ce / (e.a * e.a) + se * se / (e.b * e.b));
  const cv::Point2d pu(e.cx + r * std::cos(th), e.cy + r * std::sin(th));
  const cv::Point2d c = cam.distort_normalized({(pu.x - cam.cx) / cam.fx, (pu.y - cam.cy) / cam.fy});
  const double rad = n.dust_radius_px, target = (n.dust_level - level_bg) / contrast;
  const cv::Rect box =
      cv::Rect(
          cv::Point(static_cast<int>(std::floor(c.x - rad - 1)), static_cast<int>(std::floor(c.y - rad - 1))),
          cv::Point(static_cast<int>(std::ceil(c.x + rad + 1)) + 1, static_cast<int>(std::ceil(c.y + rad + 1)) + 1)) &
      cv::Rect(origin, u.size());
  constexpr int kS = 8;
  for (int y = box.y; y < box.y + box.height; ++y) {
    float* row = u.ptr<float>(y - origin.y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      int in = 0;
      for (int i = 0; i < kS; ++i)
        for (int j = 0; j < kS; ++j) {
          const double sx = x - 0.5 + (j + 0.5) / kS - c.x, sy = y - 0.5 + (i + 0.5) / kS - c.y;
          in += sx * sx + sy * sy <= rad * rad;
        }
      if (!in) continue;
      const double cov = static_cast<double>(in) / (kS * kS);
      float& v = row[x - origin.x];
      v = static_cast<float>(static_cast<double>(v) * (1 - cov) + target * cov);
    }
  }
}

cv::Rect occluder_rect(const Occluder& o, int h, cv::Rect frame) {
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const auto& p : o.polygon) {
    x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
  }
  x0 = std::clamp(x0, -1.0, frame.width + 1.0), x1 = std::clamp(x1, -1.0, frame.width + 1.0);
  y0 = std::clamp(y0, -1.0, frame.height + 1.0), y1 = std::clamp(y1, -1.0, frame.height + 1.0);
  const cv::Rect r(static_cast<int>(std::floor(x0)) - 1 - h, static_cast<int>(std::floor(y0)) - 1 - h,
                   static_cast<int>(std::ceil(x1) - std::floor(x0)) + 3 + 2 * h,
                   static_cast<int>(std::ceil(y1) - std::floor(y0)) + 3 + 2 * h);
  return r & frame;
}

// A patch of the contrast image; everything outside all tiles is background.
struct Tile {
  cv::Rect rect;
  cv::Mat u;  // CV_32F, rect.size()
  std::vector<const SphereWork*> spheres;
};

// Sphere regions grown by the PSF half-width, merged until disjoint. A tile
// then holds every pixel its spheres' blur reaches, and no other tile's
// spheres come within a kernel radius of it, so blurring each tile on its own
// (BORDER_REPLICATE: its border is background, except at the frame edge where
// the frame's own edge is replicated) equals blurring the whole frame.
std::vector<Tile> make_tiles(const std::vector<const SphereWork*>& order, int h, cv::Rect frame,
                             const std::vector<cv::Rect>& extra = {}) {
  std::vector<Tile> tiles;
  for (const SphereWork* w : order) {
    Tile t;
    t.rect = cv::Rect(w->region.x - h, w->region.y - h, w->region.width + 2 * h, w->region.height + 2 * h) & frame;
    t.spheres = {w};
    tiles.push_back(std::move(t));
  }
  for (const cv::Rect& r : extra)
    if (!r.empty()) tiles.push_back(Tile{r, cv::Mat(), {}});
  for (bool merged = true; merged;) {
    merged = false;
    for (std::size_t i = 0; i < tiles.size() && !merged; ++i)
      for (std::size_t j = i + 1; j < tiles.size() && !merged; ++j)
        if (!(tiles[i].rect & tiles[j].rect).empty()) {
          tiles[i].rect |= tiles[j].rect;
          // Keep the far-to-near drawing order inside the merged tile.
          std::vector<const SphereWork*> all = tiles[i].spheres;
          all.insert(all.end(), tiles[j].spheres.begin(), tiles[j].spheres.end());
          std::stable_sort(all.begin(), all.end(),
                           [](const SphereWork* a, const SphereWork* b) { return cv::norm(a->X) > cv::norm(b->X); });
          tiles[i].spheres = std::move(all);
          tiles.erase(tiles.begin() + static_cast<std::ptrdiff_t>(j));
          merged = true;
        }
  }
  return tiles;
}

// xoshiro256** (Blackman & Vigna): fast, all 64 output bits usable, fully
// specified here so that a seed means the same frame on every platform and
// OpenCV version.
class Xoshiro256 {
 public:
  explicit Xoshiro256(std::uint64_t seed) {
    for (auto& w : s_) {  // splitmix64 expansion of the seed
      seed += 0x9E3779B97F4A7C15ULL;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
      w = z ^ (z >> 31);
    }
  }
  std::uint64_t operator()() {
    const std::uint64_t r = rotl(s_[1] * 5, 7) * 9, t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return r;
  }
  double uniform() { return static_cast<double>(((*this)() >> 11) + 1) * 0x1.0p-53; }  // (0, 1]

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::array<std::uint64_t, 4> s_{};
};

// Standard normal deviates by the Marsaglia-Tsang ziggurat (128 layers),
// with the layer index and the value taken from disjoint bits of one 64-bit
// draw (Doornik's fix for the original's correlation). About 4x faster than
// cv::RNG::fill, which dominated the cost of a noisy frame.
class Ziggurat {
 public:
  Ziggurat() {
    const double m1 = 2147483648.0, vn = 9.91256303526217e-3;
    double dn = 3.442619855899, tn = dn;
    const double q = vn / std::exp(-0.5 * dn * dn);
    kn_[0] = static_cast<std::uint32_t>((dn / q) * m1);
    kn_[1] = 0;
    wn_[0] = q / m1;
    wn_[127] = dn / m1;
    fn_[0] = 1.0;
    fn_[127] = std::exp(-0.5 * dn * dn);
    for (int i = 126; i >= 1; --i) {
      dn = std::sqrt(-2 * std::log(vn / dn + std::exp(-0.5 * dn * dn)));
      kn_[static_cast<std::size_t>(i + 1)] = static_cast<std::uint32_t>((dn / tn) * m1);
      tn = dn;
      fn_[static_cast<std::size_t>(i)] = std::exp(-0.5 * dn * dn);
      wn_[static_cast<std::size_t>(i)] = dn / m1;
    }
  }
  double operator()(Xoshiro256& g) const {
    for (;;) {
      const std::uint64_t bits = g();
      const auto iz = static_cast<std::size_t>(bits & 127);
      const auto hz = static_cast<std::int32_t>(static_cast<std::uint32_t>(bits >> 32));
      const std::uint32_t mag = hz < 0 ? 0u - static_cast<std::uint32_t>(hz) : static_cast<std::uint32_t>(hz);
      const double x = hz * wn_[iz];
      if (mag < kn_[iz]) return x;  // inside the layer's rectangle: ~99 % of draws
      if (iz == 0) {                // the tail beyond r, by Marsaglia's exponential method
        const double r = 3.442619855899;
        double tx, ty;
        do {
          tx = -std::log(g.uniform()) / r;
          ty = -std::log(g.uniform());
        } while (ty + ty < tx * tx);
        return hz > 0 ? r + tx : -r - tx;
      }
      if (fn_[iz] + g.uniform() * (fn_[iz - 1] - fn_[iz]) < std::exp(-0.5 * x * x)) return x;
    }
  }

 private:
  std::array<std::uint32_t, 128> kn_{};
  std::array<double, 128> wn_{}, fn_{};
};

// Seeded i.i.d. Gaussian noise, generated row by row so that the float and
// the 8-bit paths draw the same numbers without a full-frame noise buffer.
class RowNoise {
 public:
  RowNoise(const NoiseSpec& n, int width)
      : gen_(n.seed), sigma_(n.gaussian_sigma), buf_(static_cast<std::size_t>(width)) {}
  bool active() const { return sigma_ > 0; }
  const float* next() {
    for (float& v : buf_) v = static_cast<float>(sigma_ * zig_(gen_));
    return buf_.data();
  }

 private:
  Xoshiro256 gen_;
  Ziggurat zig_;
  double sigma_;
  std::vector<float> buf_;
};

template <class T>
T store(float v) {
  if constexpr (std::is_same_v<T, float>)
    return v;
  else
    return cv::saturate_cast<T>(v);  // round to nearest, saturate
}

// Each pixel is replaced with probability p by 0 or 255 (even odds). Gaps
// between hits are drawn from the geometric distribution instead of one
// number per pixel. Own stream, so the pattern does not depend on sigma.
template <class T>
void salt_and_pepper(cv::Mat& img, const NoiseSpec& n) {
  const double p = n.salt_pepper_density;
  if (p <= 0) return;
  CV_Assert(img.isContinuous());
  Xoshiro256 gen(n.seed ^ 0x5DEECE66DULL);
  T* data = img.ptr<T>();
  const auto total = static_cast<std::uint64_t>(img.total());
  const double log_q = std::log1p(-p);
  std::uint64_t idx = 0;
  for (;;) {
    if (p < 1) {
      const double gap = std::floor(std::log(gen.uniform()) / log_q);
      if (!(gap < static_cast<double>(total - idx))) break;
      idx += static_cast<std::uint64_t>(gap);
    }
    if (idx >= total) break;
    data[idx] = (gen() >> 63) ? store<T>(255.0f) : store<T>(0.0f);
    ++idx;
  }
}

// Frame = illumination x (background level + contrast * tiles) + Gaussian
// noise, quantised to T, then salt-and-pepper. One pass over the frame, no
// full-size scratch. Without a light field (NuisanceSpec) the illumination is
// exactly 1 and the frame is what it was before the field existed.
template <class T>
cv::Mat compose(cv::Size size, const std::vector<Tile>& tiles, double level_bg, double level_fg, const NoiseSpec& noise,
                const NuisanceSpec& nuisance) {
  cv::Mat out(size, cv::traits::Type<T>::value);
  RowNoise rn(noise, size.width);
  std::vector<float> row(static_cast<std::size_t>(size.width));
  const float bg = static_cast<float>(level_bg);
  const double contrast = level_fg - level_bg;
  const T bg_stored = store<T>(bg);
  if (nuisance.light_field()) {
    const double hw = 0.5 * size.width, hh = 0.5 * size.height, inv_rc2 = 1 / (hw * hw + hh * hh);
    std::vector<float> level(static_cast<std::size_t>(size.width));
    for (int y = 0; y < size.height; ++y) {
      T* dst = out.ptr<T>(y);
      std::fill(level.begin(), level.end(), bg);
      for (const Tile& t : tiles) {
        if (y < t.rect.y || y >= t.rect.y + t.rect.height) continue;
        const float* u = t.u.ptr<float>(y - t.rect.y);
        for (int x = 0; x < t.rect.width; ++x)
          level[static_cast<std::size_t>(t.rect.x + x)] += static_cast<float>(contrast * static_cast<double>(u[x]));
      }
      const float* z = rn.active() ? rn.next() : nullptr;
      const double dy = y - hh, gy = nuisance.gradient_y * (y / static_cast<double>(size.height) - 0.5);
      for (int x = 0; x < size.width; ++x) {
        const double dx = x - hw;
        const double gain = (1 - (1 - nuisance.vignetting_corner) * (dx * dx + dy * dy) * inv_rc2) *
                            (1 + nuisance.gradient_x * (x / static_cast<double>(size.width) - 0.5) + gy);
        const float v = static_cast<float>(gain * static_cast<double>(level[static_cast<std::size_t>(x)]));
        dst[x] = store<T>(z ? v + z[x] : v);
      }
    }
    salt_and_pepper<T>(out, noise);
    return out;
  }
  for (int y = 0; y < size.height; ++y) {
    T* dst = out.ptr<T>(y);
    bool plain = !rn.active();
    for (const Tile& t : tiles)
      if (y >= t.rect.y && y < t.rect.y + t.rect.height) plain = false;
    if (plain) {
      std::fill(dst, dst + size.width, bg_stored);
      continue;
    }
    if (rn.active()) {
      const float* z = rn.next();
      for (int x = 0; x < size.width; ++x) row[static_cast<std::size_t>(x)] = bg + z[x];
    } else {
      std::fill(row.begin(), row.end(), bg);
    }
    for (const Tile& t : tiles) {
      if (y < t.rect.y || y >= t.rect.y + t.rect.height) continue;
      const float* u = t.u.ptr<float>(y - t.rect.y);
      for (int x = 0; x < t.rect.width; ++x)
        row[static_cast<std::size_t>(t.rect.x + x)] += static_cast<float>(contrast * static_cast<double>(u[x]));
    }
    for (int x = 0; x < size.width; ++x) dst[x] = store<T>(row[static_cast<std::size_t>(x)]);
  }
  salt_and_pepper<T>(out, noise);
  return out;
}

// A finished noiseless float image -> noise -> T (the ellipse images).
template <class T>
cv::Mat add_noise_as(const cv::Mat& levels, const NoiseSpec& noise) {
  cv::Mat out(levels.size(), cv::traits::Type<T>::value);
  RowNoise rn(noise, levels.cols);
  for (int y = 0; y < levels.rows; ++y) {
    const float* src = levels.ptr<float>(y);
    T* dst = out.ptr<T>(y);
    if (rn.active()) {
      const float* z = rn.next();
      for (int x = 0; x < levels.cols; ++x) dst[x] = store<T>(src[x] + z[x]);
    } else {
      for (int x = 0; x < levels.cols; ++x) dst[x] = store<T>(src[x]);
    }
  }
  salt_and_pepper<T>(out, noise);
  return out;
}

struct SceneLayers {
  std::vector<SphereTruth> truth;
  std::vector<Tile> tiles;
  double level_bg = 0, level_fg = 0;
};

SceneLayers render_layers(const SceneSpec& scene) {
  validate(scene);
  SceneLayers L;
  L.truth.resize(scene.spheres.size());
  std::vector<SphereWork> work(scene.spheres.size());
  for (std::size_t i = 0; i < scene.spheres.size(); ++i) {
    L.truth[i] = sphere_truth(scene, scene.spheres[i], work[i]);
  }
  // Far to near: each nearer sphere is composited over what lies behind it.
  std::vector<const SphereWork*> order;
  for (std::size_t i = 0; i < work.size(); ++i)
    if (L.truth[i].imaged && !work[i].region.empty()) order.push_back(&work[i]);
  std::stable_sort(order.begin(), order.end(),
                   [](const SphereWork* a, const SphereWork* b) { return cv::norm(a->X) > cv::norm(b->X); });

  const int h = blur_halfwidth(scene.blur_sigma_px);
  const cv::Rect frame(0, 0, scene.size.width, scene.size.height);
  std::vector<cv::Rect> occluder_rects;
  for (const Occluder& o : scene.occluders) occluder_rects.push_back(occluder_rect(o, h, frame));
  L.tiles = make_tiles(order, h, frame, occluder_rects);
  const Lens lens(scene.camera);
  L.level_bg = scene.background;
  L.level_fg = scene.foreground;
  if (scene.look == Look::backlit) std::swap(L.level_bg, L.level_fg);
  const NuisanceSpec& nz = scene.nuisance;
  for (Tile& t : L.tiles) {
    t.u = cv::Mat(t.rect.size(), CV_32F, cv::Scalar(0));
    for (const SphereWork* w : t.spheres) draw_sphere(scene, lens, *w, t.u, t.rect.tl());
    if (nz.any()) {
      for (const SphereWork* w : t.spheres) {
        const auto i = static_cast<std::size_t>(w - work.data());
        draw_highlight(nz, L.truth[i], L.level_fg - L.level_bg, t.u, t.rect.tl());
        if (nz.dust_sphere < 0 || static_cast<std::size_t>(nz.dust_sphere) == i)
          draw_dust(nz, scene.camera, L.truth[i], L.level_bg, L.level_fg - L.level_bg, t.u, t.rect.tl());
      }
    }
    // Occluders lie in front of everything; each tile holds the part of
    // every occluder that falls inside it.
    for (std::size_t k = 0; k < scene.occluders.size(); ++k)
      if (!(occluder_rects[k] & t.rect).empty())
        draw_occluder(scene.occluders[k], (scene.occluders[k].level - L.level_bg) / (L.level_fg - L.level_bg), t.u,
                      t.rect.tl());
    if (h > 0) {
      cv::Mat blurred;
      cv::GaussianBlur(t.u, blurred, cv::Size(2 * h + 1, 2 * h + 1), scene.blur_sigma_px, scene.blur_sigma_px,
                       cv::BORDER_REPLICATE);
      t.u = blurred;
    }
  }
  return L;
}

// The cluttered-scene composition (SceneBackdrop): full-frame float layers,
// backdrop + (sphere level - backdrop) x coverage, then the occluder, then
// noise as compose() adds it. Only used when the backdrop is active, so plain
// scenes keep compose()'s frames bit for bit.
template <class T>
cv::Mat compose_backdrop(const SceneSpec& scene, const SceneLayers& L) {
  const SceneBackdrop& bd = scene.backdrop;
  const cv::Size size = scene.size;
  cv::Mat B;
  if (bd.image.empty())
    B = cv::Mat(size, CV_32F, cv::Scalar(L.level_bg));
  else
    bd.image.convertTo(B, CV_32F);
  cv::Mat F(size, CV_32F, cv::Scalar(L.level_fg));
  if (bd.top_light > 0) {
    for (const SphereTruth& t : L.truth) {
      if (!t.imaged || t.bbox.empty()) continue;
      const double yc = t.bbox.y + 0.5 * (t.bbox.height - 1), half = std::max(1.0, 0.5 * t.bbox.height);
      for (int y = t.bbox.y; y < t.bbox.y + t.bbox.height; ++y) {
        const double u = std::clamp((y - yc) / half, -1.0, 1.0);  // -1 top, +1 bottom
        const float level = static_cast<float>(L.level_fg * (1 - bd.top_light * 0.5 * (u + 1)));
        float* f = F.ptr<float>(y);
        for (int x = t.bbox.x; x < t.bbox.x + t.bbox.width; ++x) f[x] = level;
      }
    }
  }
  cv::Mat U(size, CV_32F, cv::Scalar(0));
  for (const Tile& t : L.tiles) U(t.rect) += t.u;
  cv::Mat V = B + (F - B).mul(U);
  if (!bd.occluder_alpha.empty()) {
    cv::Mat O;
    bd.occluder_image.convertTo(O, CV_32F);
    V = V.mul(1.0 - bd.occluder_alpha) + O.mul(bd.occluder_alpha);
  }
  cv::Mat out(size, cv::traits::Type<T>::value);
  RowNoise rn(scene.noise, size.width);
  for (int y = 0; y < size.height; ++y) {
    const float* v = V.ptr<float>(y);
    T* dst = out.ptr<T>(y);
    const float* z = rn.active() ? rn.next() : nullptr;
    for (int x = 0; x < size.width; ++x) dst[x] = store<T>(z ? v[x] + z[x] : v[x]);
  }
  salt_and_pepper<T>(out, scene.noise);
  return out;
}

}  // namespace

cv::Mat render_spheres_float(const SceneSpec& scene, std::vector<SphereTruth>* truth_out) {
  SceneLayers L = render_layers(scene);
  cv::Mat img = scene.backdrop.active()
                    ? compose_backdrop<float>(scene, L)
                    : compose<float>(scene.size, L.tiles, L.level_bg, L.level_fg, scene.noise, scene.nuisance);
  if (truth_out) *truth_out = std::move(L.truth);
  return img;
}

RenderedFrame render_spheres(const SceneSpec& scene) {
  SceneLayers L = render_layers(scene);
  RenderedFrame f;
  f.image = scene.backdrop.active()
                ? compose_backdrop<std::uint8_t>(scene, L)
                : compose<std::uint8_t>(scene.size, L.tiles, L.level_bg, L.level_fg, scene.noise, scene.nuisance);
  f.truth = std::move(L.truth);
  return f;
}

namespace {
cv::Mat ellipse_levels(const EllipseImageSpec& spec) {
  require(spec.size.width > 0 && spec.size.height > 0, "size must be non-empty");
  require(spec.supersample >= 1 && spec.supersample <= 64, "supersample must be in [1, 64]");
  require(spec.ellipse.a > 0 && spec.ellipse.b > 0 && std::isfinite(spec.ellipse.a) && std::isfinite(spec.ellipse.b) &&
              std::isfinite(spec.ellipse.cx) && std::isfinite(spec.ellipse.cy) && std::isfinite(spec.ellipse.angle_deg),
          "ellipse semi-axes must be > 0 and all parameters finite");
  require(spec.blur_ksize == 0 || (spec.blur_ksize > 0 && spec.blur_ksize % 2 == 1), "blur_ksize must be 0 or odd");
  require(std::isfinite(spec.blur_sigma) && spec.blur_sigma >= 0, "blur_sigma must be >= 0");
  validate_noise(spec.noise);

  const Ellipse& e = spec.ellipse;
  const double th = e.angle_deg * std::numbers::pi / 180.0, ct = std::cos(th), st = std::sin(th);
  const double ia2 = 1 / (e.a * e.a), ib2 = 1 / (e.b * e.b);
  // M = Rot diag(1/a^2, 1/b^2) Rot^T: inside where (p - c)^T M (p - c) <= 1.
  const double m00 = ct * ct * ia2 + st * st * ib2, m01 = ct * st * (ia2 - ib2), m11 = st * st * ia2 + ct * ct * ib2;
  // G = 1 - (q_a/a)^2 - (q_b/b)^2 in the ellipse's own axes; G >= 0 inside.
  const auto G = [&](double px, double py, double& qa, double& qb) {
    const double dx = px - e.cx, dy = py - e.cy;
    qa = ct * dx + st * dy;
    qb = -st * dx + ct * dy;
    return 1 - qa * qa * ia2 - qb * qb * ib2;
  };
  const double hx = std::sqrt(e.a * e.a * ct * ct + e.b * e.b * st * st);
  const double hy = std::sqrt(e.a * e.a * st * st + e.b * e.b * ct * ct);
  const auto px_of = [](double v) { return static_cast<int>(std::floor(std::clamp(v, -1e9, 1e9) + 0.5)); };
  const cv::Rect region = cv::Rect(cv::Point(px_of(e.cx - hx) - 1, px_of(e.cy - hy) - 1),
                                   cv::Point(px_of(e.cx + hx) + 2, px_of(e.cy + hy) + 2)) &
                          cv::Rect(0, 0, spec.size.width, spec.size.height);

  const int S = spec.supersample;
  const double margin = 1.0 + 2.0 / std::min(e.a, e.b);
  std::vector<double> offs(static_cast<std::size_t>(S));
  for (int k = 0; k < S; ++k) offs[static_cast<std::size_t>(k)] = (k + 0.5) / S - 0.5;

  cv::Mat coverage(spec.size, CV_32F, cv::Scalar(0));
  for (int y = region.y; y < region.y + region.height; ++y) {
    float* row = coverage.ptr<float>(y);
    for (int x = region.x; x < region.x + region.width; ++x) {
      double qa, qb;
      const double g = G(x, y, qa, qb);
      const double grad = 2 * std::sqrt(qa * qa * ia2 * ia2 + qb * qb * ib2 * ib2);
      const double dist = grad > 0 ? g / grad : 1e300;
      if (dist < -margin) continue;
      if (dist > margin) {
        row[x] = 1.0f;
        continue;
      }
      // Exact along the axis closer to the edge normal, S lines across it
      // (as for the spheres). G along a line: 1 - (w + D t)^T M (w + D t).
      const bool along_x = std::abs(ct * qa * ia2 - st * qb * ib2) >= std::abs(st * qa * ia2 + ct * qb * ib2);
      const double A = -(along_x ? m00 : m11);
      double cov = 0;
      for (int i = 0; i < S; ++i) {
        const double o = offs[static_cast<std::size_t>(i)];
        const double wx = x - e.cx + (along_x ? 0.0 : o), wy = y - e.cy + (along_x ? o : 0.0);
        const double Mw0 = m00 * wx + m01 * wy, Mw1 = m01 * wx + m11 * wy;
        const double B = -2 * (along_x ? Mw0 : Mw1);
        const double C = 1 - (wx * Mw0 + wy * Mw1);
        double lo, hi;
        if (covered_interval(A, B, C, lo, hi)) cov += hi - lo;
      }
      row[x] = static_cast<float>(cov / S);
    }
  }
  cv::Mat img;
  coverage.convertTo(img, CV_32F, spec.foreground - spec.background, spec.background);
  if (spec.blur_ksize > 1)
    cv::GaussianBlur(img, img, cv::Size(spec.blur_ksize, spec.blur_ksize), spec.blur_sigma, spec.blur_sigma);
  return img;
}
}  // namespace

cv::Mat render_ellipse_image_float(const EllipseImageSpec& spec) {
  return add_noise_as<float>(ellipse_levels(spec), spec.noise);
}

cv::Mat render_ellipse_image(const EllipseImageSpec& spec) {
  return add_noise_as<std::uint8_t>(ellipse_levels(spec), spec.noise);
}

}  // namespace sphered::sim
