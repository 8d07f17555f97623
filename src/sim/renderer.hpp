#pragma once
// The simulator renderer: exact synthetic frames with analytic ground truth.
// Ground truth is for checking only; nothing in the measurement path reads it.
// Pure functions (deterministic for a given seed); thread-safe: no shared
// mutable state, so concurrent calls on different scenes (or the same one) are fine.
//
// Preconditions (a malformed spec is a programming or configuration error and
// throws std::invalid_argument; validate user input before the per-frame path):
// non-empty size, supersample in [1, 64], radius > 0, fx, fy > 0, sigmas >= 0,
// salt_pepper_density and lambert_ambient in [0, 1], blur_ksize 0 or odd >= 1,
// and scene.camera.image_size (when set) equal to scene.size.
// A sphere that is not wholly in front of the camera (z <= r) is data, not an
// error: it is not drawn and its truth says imaged = false.
//
// Method: a pixel's value is the exact area mean over the pixel square (OpenCV
// convention: pixel (i, j) covers [j - 1/2, j + 1/2] x [i - 1/2, i + 1/2]) of
// "this ray, undistorted by the camera model, lies inside the cone tangent to
// the sphere". Only pixels near the silhouette are integrated; the lens is
// linearised per pixel (error < 3e-5 px for the paper camera). The rendered
// edge lies on the truth ellipse, distorted, to ~5e-4 px mean (test).
// Cost (2592 x 1944, three r ~ 107 px spheres, one loaded core): ~10-14 ms
// bright/backlit, ~15-19 ms lambert, plus ~15-25 ms for Gaussian noise over
// the whole frame; supersample barely matters (per-pixel undistortion dominates).
#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/camera_model.hpp"
#include "sphered/enum_names.hpp"
#include "sphered/geometry.hpp"

namespace sphered::sim {

enum class Look {
  bright,   // flat bright sphere on a dark background
  backlit,  // dark sphere on a bright background
  lambert,  // Lambert-shaded sphere lit from the camera: contrast drops toward the limb
};
// camera.sim.look
inline constexpr EnumTable<Look, 3> kLookNames{
    {{Look::bright, "bright"}, {Look::backlit, "backlit"}, {Look::lambert, "lambert"}}};
const char* to_string(Look l);
std::optional<Look> look_from_string(std::string_view s);  // inverse of to_string

// The paper's calibration (2592 x 1944, 5 mm lens, 2.2 um pixels): fx 2303.012,
// fy 2303.633, cx 1344.870, cy 1010.973, k1 -0.123, k2 0.132, p1 -0.000382,
// p2 -0.000755, k3 0.027.
CameraModel paper_camera();

struct SphereSpec {
  cv::Vec3d center_mm;  // camera frame, x right, y down, z forward
  double radius_mm = 14.0;
};

// Gaussian noise is added before quantisation, then each pixel is replaced
// with probability salt_pepper_density by 0 or 255 (even odds). Generators are
// defined in the renderer (xoshiro256**, ziggurat), so a seed gives the same
// frame on every platform and library version.
struct NoiseSpec {
  double gaussian_sigma = 0;       // grey levels
  double salt_pepper_density = 0;  // fraction of pixels set to 0 or 255
  std::uint64_t seed = 1;
};

// Cluttered scenes: a textured backdrop, something in front of the sphere (its
// support, a fixture) and light from above. All off by default; off, the frame
// is bit-identical to the plain scene's. The sphere silhouettes and their truth
// are unchanged; the backdrop mixes with them by pixel coverage after the PSF
// (exact where the backdrop is smooth across the blur width).
struct SceneBackdrop {
  // Grey levels behind the spheres (CV_8UC1 or CV_32FC1, scene.size); empty =
  // the flat `background` level.
  cv::Mat image;
  // In front of everything: alpha (CV_32FC1 in [0, 1], scene.size; blur it for
  // a soft edge) of occluder_image (CV_8UC1 or CV_32FC1, scene.size). Empty = none.
  cv::Mat occluder_alpha, occluder_image;
  // Light from above: a sphere's level falls linearly from `foreground` at the
  // top of its disc to (1 - top_light) x that at the bottom. 0 = off.
  double top_light = 0;
  bool active() const { return !image.empty() || !occluder_alpha.empty() || top_light != 0; }
};

// Envelope nuisances of the edge side (issue #11): what a real cell adds to the
// ideal scene. Every default leaves the frame bit-identical to a scene without
// them. Kept in one block (the occluder of the partial-occlusion work is a
// separate field of SceneSpec).
struct NuisanceSpec {
  // Specular highlight: a Gaussian spot added inside every sphere before the
  // PSF, highlight_level grey levels at its peak (saturates at 255 when the
  // sum exceeds it), sigma highlight_radius x the sphere's image radius,
  // centred highlight_offset x the image radius from the projected centre.
  double highlight_level = 0;  // 0 = none
  double highlight_radius = 0.12;
  cv::Point2d highlight_offset{-0.3, -0.25};
  // Illumination field multiplying the whole frame (sphere and background):
  // vignetting 1 - (1 - vignetting_corner) (r / r_corner)^2 about the frame
  // centre (vignetting_corner = relative light at the corners, 1 = none), times
  // a linear gradient 1 + gradient_x (x / W - 1/2) + gradient_y (y / H - 1/2).
  double vignetting_corner = 1;
  double gradient_x = 0, gradient_y = 0;
  // Dust speck on the rim: a disc of dust_radius_px at grey level dust_level,
  // centred on the silhouette of sphere dust_sphere (-1 = every sphere) at
  // dust_angle_deg (image angle from the projected centre, 0 = +x, 90 = +y),
  // drawn before the PSF with exact-ish (8 x 8 supersampled) coverage.
  double dust_radius_px = 0;  // 0 = none
  double dust_level = 20;
  double dust_angle_deg = 0;
  int dust_sphere = -1;
  bool any() const {
    return highlight_level != 0 || vignetting_corner != 1 || gradient_x != 0 || gradient_y != 0 || dust_radius_px > 0;
  }
  bool light_field() const { return vignetting_corner != 1 || gradient_x != 0 || gradient_y != 0; }
};

// A straight-edged object in front of the spheres (issue #11, partial
// occlusion): a convex polygon in distorted pixel coordinates (e.g. a rotated
// rectangle), drawn with exact area coverage at a flat grey level over spheres
// and background, before the PSF (it is in the scene, so it blurs like them).
struct Occluder {
  std::vector<cv::Point2d> polygon;  // convex, >= 3 vertices, either orientation
  double level = 0;                  // grey level
};

struct SceneSpec {
  CameraModel camera;  // intrinsics + distortion used to render
  cv::Size size{2592, 1944};
  std::vector<SphereSpec> spheres;
  Look look = Look::bright;
  double background = 20;         // grey level
  double foreground = 200;        // sphere level (bright/backlit: flat; lambert: at the disk centre)
  double lambert_ambient = 0.35;  // lambert: fraction of contrast kept at the silhouette
  double blur_sigma_px = 0;       // Gaussian PSF sigma, pixels (0 = none); kernel +-ceil(4 sigma),
                                  // BORDER_REPLICATE at the frame edge
  NoiseSpec noise;
  int supersample = 16;    // boundary pixels only: the pixel is cut into this many lines across
                           // the edge, each integrated exactly (lambert: shaded at this many
                           // points per line); pixels wholly in or out cost one evaluation
  SceneBackdrop backdrop;  // cluttered scenes (off by default; nuisances below apply only without it)
  NuisanceSpec nuisance;   // highlight, vignetting, light gradient, dust speck (default: none)

  // ---- Occluders (partial occlusion, issue #11) --------------------------
  // Drawn over everything in the given order. Empty (the default): the frame
  // is bit-identical to one rendered without this block. Needs
  // foreground != background.
  std::vector<Occluder> occluders;
};

struct SphereTruth {
  cv::Vec3d center_mm;
  double radius_mm = 0;
  cv::Point2d projected_center_px;  // pinhole projection of the centre, undistorted px
  cv::Point2d projected_center_distorted_px;
  Ellipse ellipse_undistorted;  // exact silhouette ellipse, undistorted px
  Conic conic_undistorted;      // the same silhouette as a conic, undistorted px (K^-T Q K^-1)
  cv::Rect bbox;                // pixels the distorted silhouette touches, clipped to the frame
                                // (empty when it misses the frame)
  bool fully_visible = true;    // silhouette plus 3 sigma blur margin inside the frame
  bool imaged = true;           // false: z <= r, not drawn, ellipse/conic/bbox empty
};

struct RenderedFrame {
  cv::Mat image;  // CV_8UC1
  std::vector<SphereTruth> truth;
};

// truth[i] belongs to scene.spheres[i]. Overlapping spheres: the nearer one
// (smaller |centre|) is composited over the farther one by its pixel coverage.
RenderedFrame render_spheres(const SceneSpec& scene);
// The same scene before quantisation: CV_32FC1 grey levels after PSF, Gaussian
// noise and salt-and-pepper, not clamped. render_spheres(s).image equals this
// rounded and saturated to 8 bits, pixel for pixel.
cv::Mat render_spheres_float(const SceneSpec& scene, std::vector<SphereTruth>* truth = nullptr);

// The paper's plain-ellipse test images (no camera): a filled ellipse with
// exact area coverage, then an optional k x k Gaussian blur (cv::GaussianBlur
// with sigma 0, as the paper's 5 x 5 blur) and noise.
struct EllipseImageSpec {
  cv::Size size{140, 140};
  Ellipse ellipse;  // centre, semi-axes, angle: the truth
  double background = 20, foreground = 200;
  int blur_ksize = 5;     // 0 = no blur
  double blur_sigma = 0;  // 0 = OpenCV's default for the kernel size
  NoiseSpec noise;
  int supersample = 16;  // lines per boundary pixel, as SceneSpec::supersample
};
cv::Mat render_ellipse_image(const EllipseImageSpec& spec);        // CV_8UC1
cv::Mat render_ellipse_image_float(const EllipseImageSpec& spec);  // CV_32FC1, before quantisation

}  // namespace sphered::sim
