#include "sphered/capture/camera_config.hpp"

#include <cmath>
#include <limits>

#include "sphered/config.hpp"
#include "sphered/config_reader.hpp"
#include "sphered/io/image_decode.hpp"

namespace sphered {

namespace {

int to_int(std::int64_t v) { return static_cast<int>(v); }

// The simulator renders every frame in memory (with supersampling): beyond
// 8192 px a side a frame costs seconds and gigabytes, far past any sensor it
// stands in for.
constexpr int kSimMaxSide = 8192;

cv::Vec3d vec3(ConfigSection& s, const std::string& key, const cv::Vec3d& def) {
  if (!s.has(key)) {
    s.raw(key);
    return def;
  }
  const auto v = s.numbers(key, 3, 3);
  return {v[0], v[1], v[2]};
}

void parse_hardware(ConfigSection& s, CameraConfig& c) {
  // Shared by aravis and v4l2 (see the header): parsed once, copied to both.
  const std::string device = s.string("device", "");
  c.aravis.device = device;
  c.v4l2.device = device.empty() ? c.v4l2.device : device;

  if (s.has("roi")) {
    const auto r = s.numbers("roi", 4, 4);
    for (double v : r) {
      if (v < 0 || v > 65535 || v != std::floor(v))
        s.fail("roi", ConfigSection::render(s.raw("roi")), "must be [x, y, width, height], integers in [0, 65535]");
    }
    c.aravis.roi_x = static_cast<int>(r[0]);
    c.aravis.roi_y = static_cast<int>(r[1]);
    c.aravis.roi_width = static_cast<int>(r[2]);
    c.aravis.roi_height = static_cast<int>(r[3]);
    if (c.backend == "v4l2" && (r[0] != 0 || r[1] != 0))
      s.fail("roi", ConfigSection::render(s.raw("roi")),
             "the v4l2 backend sets only the image size: x and y must be 0");
    c.v4l2.width = c.aravis.roi_width;
    c.v4l2.height = c.aravis.roi_height;
  } else {
    s.raw("roi");
  }
  c.aravis.exposure_us = s.number("exposure_us", c.aravis.exposure_us, 1, 10'000'000);
  c.aravis.gain_db = s.number("gain_db", c.aravis.gain_db, -20, 60);
  const double rate = s.number("frame_rate_hz", c.fps, 0.1, 1000);
  c.aravis.frame_rate_hz = rate;
  c.v4l2.frame_rate_hz = rate;
  c.aravis.trigger = s.choice("trigger", c.aravis.trigger, {"free_run", "software", "line"});
  c.aravis.trigger_line = s.string("trigger_line", c.aravis.trigger_line);
  if (c.aravis.trigger_line.empty()) s.fail("trigger_line", "''", "must name an input line, e.g. Line0");
  const bool v4l2 = c.backend == "v4l2";
  const int buffers = to_int(s.integer("buffer_count", v4l2 ? c.v4l2.buffer_count : c.aravis.buffer_count, 2, 64));
  c.aravis.buffer_count = buffers;
  c.v4l2.buffer_count = buffers;
  c.v4l2.pixel_format = s.choice("pixel_format", c.v4l2.pixel_format,
                                 {"auto", "GREY", "YUYV", "UYVY", "NV12", "NV21", "YU12", "YV12", "BA81", "GBRG",
                                  "GRBG", "RGGB"});
  {
    ConfigSection g = s.section("gige");
    c.aravis.packet_size = to_int(g.integer("packet_size", c.aravis.packet_size, 0, 16384));
    if (c.aravis.packet_size != 0 && c.aravis.packet_size < 576)
      g.fail("packet_size", std::to_string(c.aravis.packet_size), "must be 0 (auto) or in [576, 16384]");
    c.aravis.packet_timeout_ms = to_int(g.integer("packet_timeout_ms", c.aravis.packet_timeout_ms, 1, 10000));
    c.aravis.frame_retention_ms = to_int(g.integer("frame_retention_ms", c.aravis.frame_retention_ms, 1, 60000));
    c.aravis.socket_buffer_bytes =
        to_int(g.integer("socket_buffer_bytes", c.aravis.socket_buffer_bytes, 0, 1024 * 1024 * 1024));
    g.finish();
  }
}

void parse_motion(ConfigSection& m, SimMotion& mo) {
  mo.kind = m.choice("kind", mo.kind, {"static", "linear", "circular"});
  mo.velocity_mm_s = vec3(m, "velocity_mm_s", mo.velocity_mm_s);
  mo.travel_mm = m.number("travel_mm", mo.travel_mm, 0, 1e5);
  mo.radius_mm = m.number("radius_mm", mo.radius_mm, 0, 1e5);
  mo.period_s = m.number("period_s", mo.period_s, 0.01, 1e6);
  if (mo.kind == "linear" && cv::norm(mo.velocity_mm_s) == 0)
    m.fail("velocity_mm_s", "[0, 0, 0]", "linear motion needs a non-zero velocity");
  if (mo.kind == "circular" && mo.radius_mm <= 0)
    m.fail("radius_mm", std::to_string(mo.radius_mm), "circular motion needs radius_mm > 0");
  m.finish();
}

void parse_sim(ConfigSection& s, const CameraModel& calibration, double sphere_radius_mm, SimConfig& sc) {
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
  const std::string look = s.choice("look", "bright", {"bright", "backlit", "lambert"});
  sc_scene.look = look == "backlit" ? sim::Look::backlit : look == "lambert" ? sim::Look::lambert : sim::Look::bright;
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
  for (ConfigSection& sp : s.sections("spheres", 64)) {
    sim::SphereSpec spec;
    if (!sp.has("center_mm")) sp.fail("center_mm", "<missing>", "required: [x, y, z] in mm, camera frame");
    spec.center_mm = vec3(sp, "center_mm", {});
    if (!(spec.center_mm[2] > 0)) sp.fail("center_mm", ConfigSection::render(sp.raw("center_mm")), "z must be > 0 (in front of the camera)");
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

}  // namespace

CameraConfig parse_camera_config(ConfigSection& s, const CameraModel& calibration, double sphere_radius_mm) {
  CameraConfig c;
  c.backend = s.choice("backend", c.backend, {"aravis", "v4l2", "sim", "folder"});
  c.fps = s.number("fps", c.fps, 0.1, 1000);
  c.frame_timeout_ms = to_int(s.integer("frame_timeout_ms", c.frame_timeout_ms, 10, 600000));
  c.reopen_after_ms = to_int(s.integer("reopen_after_ms", c.reopen_after_ms, 10, 3600000));
  c.reconnect_backoff_max_ms = to_int(s.integer("reconnect_backoff_max_ms", c.reconnect_backoff_max_ms, 100, 3600000));
  parse_hardware(s, c);
  {
    ConfigSection ss = s.section("sim");
    parse_sim(ss, calibration, sphere_radius_mm, c.sim);
  }
  // calibration.image_size is held to kMaxFrameSide (the largest sensor the
  // camera backends deliver) by parse_calibration(); the simulator, which
  // renders what the calibration says, has a lower limit.
  if (c.backend == "sim") {
    const cv::Size sz = c.sim.scene.size;
    if (sz.width > kSimMaxSide || sz.height > kSimMaxSide)
      throw ConfigError(c.sim.use_own_calibration ? "camera.sim.calibration.image_size" : "calibration.image_size",
                        "'" + std::to_string(sz.width) + "x" + std::to_string(sz.height) + "'",
                        "must be at most " + std::to_string(kSimMaxSide) +
                            " px a side with camera.backend sim (the simulator renders every frame in memory)");
  }
  {
    ConfigSection f = s.section("folder");
    c.folder.path = f.string("path", c.folder.path);
    c.folder.loop = f.boolean("loop", c.folder.loop);
    c.folder.image_size = calibration.image_size;
    if (c.backend == "folder" && c.folder.path.empty())
      f.fail("path", "<missing>", "required when camera.backend is folder");
    f.finish();
  }
  s.finish();
  return c;
}

void resolve_sim_radius(CameraConfig& cfg, double sphere_radius_mm) {
  for (auto& sp : cfg.sim.scene.spheres)
    if (sp.radius_mm <= 0) sp.radius_mm = sphere_radius_mm;
}

}  // namespace sphered
