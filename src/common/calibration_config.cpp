#include "sphered/calibration_config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "sphered/config_section.hpp"

namespace sphered {

namespace {

// A calibration is only usable if its distortion model is a one-to-one map
// onto the image: points must be undistorted by inverting it. Checked on the
// model itself, not on the numbers: along 72 rays from the principal point the
// undistorted radius is walked outward until the distorted point leaves the
// image (its size, else [0, 2cx] x [0, 2cy]); on the way the Jacobian of the
// map must stay positive (no fold) and the distortion may change a point's
// distance from the principal point by at most a factor of 2 (k1 = 1e10 is
// one-to-one but maps a 0.03 degree cone onto the whole sensor; real lenses
// within the 5-term model stay well inside 0.5 to 2). "" when plausible.
std::string distortion_problem(const CameraModel& cam) {
  if (!cam.has_distortion()) return {};
  const double w = cam.image_size ? cam.image_size->width : 2 * cam.cx;
  const double h = cam.image_size ? cam.image_size->height : 2 * cam.cy;
  if (!(w > 0 && h > 0)) return {};
  const auto inside = [&](cv::Point2d p) { return p.x >= -0.5 && p.y >= -0.5 && p.x <= w - 0.5 && p.y <= h - 0.5; };
  // The farthest image corner in normalised units bounds how far a ray must go.
  double r_corner = 0;
  for (double u : {-0.5, w - 0.5})
    for (double v : {-0.5, h - 0.5})
      r_corner = std::max(r_corner, std::hypot((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy));
  const int kRays = 72, kSteps = 600;
  const double r_end = 2.0 * r_corner + 1e-9, dr = r_end / kSteps;
  for (int k = 0; k < kRays; ++k) {
    const double th = 2 * M_PI * (k + 0.5) / kRays, c = std::cos(th), sn = std::sin(th);
    bool left = false;
    for (int i = 1; i <= kSteps && !left; ++i) {
      const double r = i * dr;
      const cv::Point2d x{r * c, r * sn};
      const cv::Point2d p = cam.distort_normalized(x);
      // Jacobian of normalised -> distorted pixel by central differences.
      const double e = 1e-6 * std::max(r, 1e-3);
      const cv::Point2d px1 = cam.distort_normalized({x.x + e, x.y}), px0 = cam.distort_normalized({x.x - e, x.y});
      const cv::Point2d py1 = cam.distort_normalized({x.x, x.y + e}), py0 = cam.distort_normalized({x.x, x.y - e});
      const double det = ((px1.x - px0.x) * (py1.y - py0.y) - (px1.y - px0.y) * (py1.x - py0.x)) / (4 * e * e);
      const double rd = std::hypot((p.x - cam.cx) / cam.fx, (p.y - cam.cy) / cam.fy);
      char buf[200];
      if (!std::isfinite(det) || !(det > 0)) {
        std::snprintf(buf, sizeof buf,
                      "the distortion model folds inside the image (not invertible) at pixel (%.0f, %.0f)", p.x, p.y);
        return buf;
      }
      if (!(rd >= 0.5 * r && rd <= 2.0 * r)) {
        std::snprintf(buf, sizeof buf,
                      "the distortion model scales distances from the principal point by %.3g at pixel (%.0f, %.0f) "
                      "inside the image (physically plausible: 0.5 to 2)",
                      rd / r, p.x, p.y);
        return buf;
      }
      left = !inside(p);
    }
    if (!left) return "the distortion model never reaches the image border along some direction (not invertible)";
  }
  return {};
}

}  // namespace

CameraModel parse_calibration(ConfigSection& s) {
  CameraModel cam;
  YAML::Node km = s.raw("camera_matrix");
  const std::string kkey = s.key_path("camera_matrix");
  const char* krule = "must be a 3x3 matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0";
  if (!km) throw ConfigError(kkey, "<missing>", std::string(krule) + " (required)");
  if (!km.IsSequence() || km.size() != 3) throw ConfigError(kkey, ConfigSection::render(km), krule);
  double k[3][3];
  for (int r = 0; r < 3; ++r) {
    if (!km[r].IsSequence() || km[r].size() != 3) throw ConfigError(kkey, ConfigSection::render(km), krule);
    for (int c = 0; c < 3; ++c) {
      if (!km[r][c].IsScalar() || !YAML::convert<double>::decode(km[r][c], k[r][c]) || !std::isfinite(k[r][c]))
        throw ConfigError(kkey, ConfigSection::render(km), krule);
    }
  }
  if (!(k[0][0] > 0) || !(k[1][1] > 0) || k[1][0] != 0 || k[2][0] != 0 || k[2][1] != 0 || k[2][2] != 1)
    throw ConfigError(kkey, ConfigSection::render(km), krule);
  if (k[0][1] != 0) throw ConfigError(kkey, ConfigSection::render(km), "skew (row 0, column 1) must be 0");
  cam.fx = k[0][0];
  cam.fy = k[1][1];
  cam.cx = k[0][2];
  cam.cy = k[1][2];
  if (s.has("dist_coeffs")) {
    auto d = s.numbers("dist_coeffs", 4, 5);
    for (std::size_t i = 0; i < d.size(); ++i) cam.dist[i] = d[i];
  } else {
    s.raw("dist_coeffs");
  }
  if (s.has("image_size")) {
    auto sz = s.numbers("image_size", 2, 2);
    if (sz[0] < 16 || sz[1] < 16 || sz[0] > kMaxFrameSide || sz[1] > kMaxFrameSide || sz[0] != std::floor(sz[0]) ||
        sz[1] != std::floor(sz[1]))
      s.fail("image_size", ConfigSection::render(s.raw("image_size")),
             "must be [width, height], integers in [16, " + std::to_string(kMaxFrameSide) +
                 "] (no camera backend delivers a larger frame)");
    cam.image_size = cv::Size(static_cast<int>(sz[0]), static_cast<int>(sz[1]));
  } else {
    s.raw("image_size");
  }
  if (const std::string why = distortion_problem(cam); !why.empty())
    s.fail("dist_coeffs", ConfigSection::render(s.raw("dist_coeffs")), "physically implausible calibration: " + why);
  return cam;
}

}  // namespace sphered
