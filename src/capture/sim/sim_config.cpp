#include "capture/sim/sim_config.hpp"

#include <cmath>
#include <limits>

#include "capture/hardware_keys.hpp"
#include "sphered/calibration_config.hpp"

namespace sphered {

namespace {

int to_int(std::int64_t v) { return static_cast<int>(v); }

// The simulator renders every frame in memory (with supersampling): beyond
// 8192 px a side a frame costs seconds and gigabytes, far past any sensor it
// stands in for.
constexpr int kSimMaxSide = 8192;

void parse_motion(ConfigSection& m, SimMotion& mo) {
  mo.kind = m.choice("kind", mo.kind, kMotionKindNames);
  mo.velocity_mm_s = read_vec3(m, "velocity_mm_s", mo.velocity_mm_s);
  mo.travel_mm = m.number("travel_mm", mo.travel_mm, 0, 1e5);
  mo.radius_mm = m.number("radius_mm", mo.radius_mm, 0, 1e5);
  mo.period_s = m.number("period_s", mo.period_s, 0.01, 1e6);
  if (mo.kind == MotionKind::linear && cv::norm(mo.velocity_mm_s) == 0)
    m.fail("velocity_mm_s", "[0, 0, 0]", "linear motion needs a non-zero velocity");
  if (mo.kind == MotionKind::circular && mo.radius_mm <= 0)
    m.fail("radius_mm", std::to_string(mo.radius_mm), "circular motion needs radius_mm > 0");
  m.finish();
}

}  // namespace

void parse_sim_config(ConfigSection& s, const CameraModel& calibration, double sphere_radius_mm, SimConfig& sc) {
  sim::SceneSpec& sc_scene = sc.scene;
  sc_scene.camera = calibration;
  if (s.has("calibration")) {
    ConfigSection cs = s.section("calibration");
    sc_scene.camera = parse_calibration(cs);
    cs.finish();
    sc.use_own_calibration = true;
  } else {
    s.raw("calibration");
  }
  if (sc_scene.camera.image_size) sc_scene.size = *sc_scene.camera.image_size;
  if (s.has("image_size")) {
    const auto sz = s.numbers("image_size", 2, 2);
    const std::string shown = ConfigSection::render(s.raw("image_size"));
    if (sz[0] < 16 || sz[1] < 16 || sz[0] > kSimMaxSide || sz[1] > kSimMaxSide || sz[0] != std::floor(sz[0]) ||
        sz[1] != std::floor(sz[1]))
      s.fail("image_size", shown,
             "must be [width, height], integers in [16, " + std::to_string(kSimMaxSide) + "] (the simulator's limit)");
    const cv::Size size(static_cast<int>(sz[0]), static_cast<int>(sz[1]));
    if (sc_scene.camera.image_size && *sc_scene.camera.image_size != size)
      s.fail("image_size", shown,
             "must equal the image_size of the calibration the simulator renders with (" +
                 std::to_string(sc_scene.camera.image_size->width) + "x" +
                 std::to_string(sc_scene.camera.image_size->height) + ")");
    sc_scene.size = size;
  } else {
    s.raw("image_size");
  }
  sc_scene.look = s.choice("look", sim::Look::bright, sim::kLookNames);
  // Defaults follow the look: a backlit sphere is dark on bright.
  const bool backlit = sc_scene.look == sim::Look::backlit;
  sc_scene.background = s.number("background", backlit ? 220 : sc_scene.background, 0, 255);
  sc_scene.foreground = s.number("foreground", backlit ? 25 : sc_scene.foreground, 0, 255);
  sc_scene.lambert_ambient = s.number("lambert_ambient", sc_scene.lambert_ambient, 0, 1);
  sc_scene.blur_sigma_px = s.number("blur_sigma_px", sc_scene.blur_sigma_px, 0, 20);
  sc_scene.noise.gaussian_sigma = s.number("noise_sigma", sc_scene.noise.gaussian_sigma, 0, 100);
  sc_scene.noise.salt_pepper_density = s.number("salt_pepper", sc_scene.noise.salt_pepper_density, 0, 0.5);
  sc_scene.noise.seed = static_cast<std::uint64_t>(s.integer("seed", 1, 0, std::numeric_limits<std::int64_t>::max()));
  sc_scene.supersample = to_int(s.integer("supersample", sc_scene.supersample, 1, 64));
  const double default_radius = s.number("radius_mm", sphere_radius_mm > 0 ? sphere_radius_mm : 0, 0.1, 1000);
  for (ConfigSection& sp : s.sections("spheres", 64)) {  // bounded before any entry is read
    sim::SphereSpec spec;
    if (!sp.has("center_mm")) sp.fail("center_mm", "<missing>", "required: [x, y, z] in mm, camera frame");
    spec.center_mm = read_vec3(sp, "center_mm", {});
    if (!(spec.center_mm[2] > 0))
      sp.fail("center_mm", ConfigSection::render(sp.raw("center_mm")), "z must be > 0 (in front of the camera)");
    spec.radius_mm = sp.number("radius_mm", default_radius, 0.1, 1000);
    sp.finish();
    sc_scene.spheres.push_back(spec);
  }
  {
    ConfigSection m = s.section("motion");
    parse_motion(m, sc.motion);
  }
  sc.truth_jsonl = s.string("truth_jsonl", sc.truth_jsonl);
  s.finish();
}

}  // namespace sphered
