// sphered-fake-camera: a simulated GigE Vision camera on the network.
//
// Serves a rendered sphere scene (the simulator's, with exact ground truth)
// through Aravis' fake GigE camera, so sphered (camera.backend: aravis,
// camera.device: <address>) or arv-viewer-0.8 can be pointed at it.
//
//   sphered-fake-camera [--address 127.0.0.1] [--serial SPHERED-FAKE]
//                       [--size 2592x1944] [--fps 25] [--loss-ratio 0]
//                       [--config sphered.yaml | --image scene.png]
//                       [--duration S] [--stats-interval S] [--print-truth]
//
// --config takes the calibration and camera.sim scene (spheres, look, blur,
// noise) of a sphered configuration, so the daemon measures the very scene it
// is calibrated for; without it a built-in four-sphere scene is served.
#include <arv.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "fake_gige_camera.hpp"
#include "app/config.hpp"
#include "sphered/error.hpp"
#include "sim/renderer.hpp"

namespace {

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

[[noreturn]] void usage(const char* argv0, int code) {
  std::fprintf(code == 0 ? stdout : stderr,
               "usage: %s [options]\n"
               "  --address A        interface name or IPv4 address to serve on (default 127.0.0.1)\n"
               "  --serial S         device serial number (default SPHERED-FAKE)\n"
               "  --size WxH         sensor size (default 2592x1944, or the config's camera.sim.image_size)\n"
               "  --fps F            initial frame rate; clients may set their own (default 25)\n"
               "  --loss-ratio R     fraction of GVSP packets to drop, 0..1 (default 0)\n"
               "  --config FILE      serve the camera.sim scene of this sphered config, rendered with its calibration\n"
               "  --image FILE       serve this 8-bit image instead of a rendered scene\n"
               "  --duration S       exit after S seconds (default: run until SIGINT/SIGTERM)\n"
               "  --stats-interval S print the frame count every S seconds (default 10, 0 = never)\n"
               "  --print-truth      print each sphere's ground truth (centre mm, projected centre px)\n",
               argv0);
  std::exit(code);
}

// The default scene: four 14 mm spheres 300-330 mm in front of the paper's
// camera (2592x1944, 5 mm lens), slightly blurred and noisy like a real lens.
sphered::sim::SceneSpec default_scene(cv::Size size) {
  sphered::sim::SceneSpec s;
  s.camera = sphered::sim::paper_camera();
  if (size != cv::Size(2592, 1944)) {
    // Same optics on another sensor size: scale the intrinsics.
    const double kx = size.width / 2592.0, ky = size.height / 1944.0;
    s.camera.fx *= kx;
    s.camera.cx *= kx;
    s.camera.fy *= ky;
    s.camera.cy *= ky;
  }
  s.camera.image_size = size;
  s.size = size;
  s.spheres = {{{-80, -30, 310}, 14}, {{60, 20, 300}, 14}, {{0, 45, 290}, 14}, {{100, -50, 330}, 14}};
  s.look = sphered::sim::Look::bright;
  s.blur_sigma_px = 1.2;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = 7;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  sphered::fake_gige::Options opt;
  std::string config_path, image_path;
  double duration_s = 0, stats_interval_s = 10;
  bool size_given = false, print_truth = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) usage(argv[0], 2);
        return argv[++i];
      };
      if (a == "--address")
        opt.address = value();
      else if (a == "--serial")
        opt.serial = value();
      else if (a == "--size") {
        const std::string v = value();
        int w = 0, h = 0;
        if (std::sscanf(v.c_str(), "%dx%d", &w, &h) != 2 || w <= 0 || h <= 0) {
          throw sphered::ConfigError("--size", v, "must be WIDTHxHEIGHT");
        }
        opt.sensor = {w, h};
        size_given = true;
      } else if (a == "--fps")
        opt.frame_rate_hz = std::stod(value());
      else if (a == "--loss-ratio")
        opt.gvsp_loss_ratio = std::stod(value());
      else if (a == "--config")
        config_path = value();
      else if (a == "--image")
        image_path = value();
      else if (a == "--duration")
        duration_s = std::stod(value());
      else if (a == "--stats-interval")
        stats_interval_s = std::stod(value());
      else if (a == "--print-truth")
        print_truth = true;
      else if (a == "-h" || a == "--help")
        usage(argv[0], 0);
      else {
        std::fprintf(stderr, "unknown option %s\n", a.c_str());
        usage(argv[0], 2);
      }
    }
    if (!config_path.empty() && !image_path.empty()) {
      throw sphered::ConfigError("--config/--image", "both", "give one scene source");
    }
    if (!(opt.frame_rate_hz > 0 && opt.frame_rate_hz <= 1000)) {
      throw sphered::ConfigError("--fps", std::to_string(opt.frame_rate_hz), "must be in (0, 1000]");
    }
    if (!(opt.gvsp_loss_ratio >= 0 && opt.gvsp_loss_ratio <= 1)) {
      throw sphered::ConfigError("--loss-ratio", std::to_string(opt.gvsp_loss_ratio), "must be in [0, 1]");
    }

    cv::Mat image;
    if (!image_path.empty()) {
      image = cv::imread(image_path, cv::IMREAD_GRAYSCALE);
      if (image.empty()) throw sphered::StartupError("cannot read image " + image_path);
      if (!size_given) opt.sensor = image.size();
      if (image.size() != opt.sensor) {
        throw sphered::StartupError("image " + image_path + " is " + std::to_string(image.cols) + "x" +
                                    std::to_string(image.rows) + ", not the sensor size");
      }
    } else {
      sphered::sim::SceneSpec scene = default_scene(opt.sensor);
      if (!config_path.empty()) {
        const sphered::Config cfg = sphered::load_config(config_path);
        scene = cfg.camera.sim.scene;
        if (!cfg.camera.sim.use_own_calibration) scene.camera = cfg.calibration;
        for (auto& s : scene.spheres) {
          if (s.radius_mm <= 0) s.radius_mm = cfg.pipeline.radius_mm;
        }
        if (scene.spheres.empty()) {
          throw sphered::StartupError(config_path + ": camera.sim.spheres is empty: nothing to render");
        }
        if (size_given) scene.size = opt.sensor;
        opt.sensor = scene.size;
      }
      const auto t0 = std::chrono::steady_clock::now();
      sphered::sim::RenderedFrame r = sphered::sim::render_spheres(scene);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      std::printf("rendered %zu spheres at %dx%d in %.0f ms\n", scene.spheres.size(), scene.size.width,
                  scene.size.height, ms);
      if (print_truth) {
        for (std::size_t i = 0; i < r.truth.size(); ++i) {
          const auto& t = r.truth[i];
          std::printf("  sphere %zu: centre [%.3f, %.3f, %.3f] mm r %.3f mm, projected (%.3f, %.3f) px%s\n", i,
                      t.center_mm[0], t.center_mm[1], t.center_mm[2], t.radius_mm, t.projected_center_px.x,
                      t.projected_center_px.y, t.fully_visible ? "" : " (not fully visible)");
        }
      }
      image = r.image;
    }

    sphered::fake_gige::FakeGigeCamera cam(opt, image);
    std::printf("serving GigE Vision camera '%s' on %s: %dx%d Mono8, %.3g fps, GVSP loss ratio %g\n",
                opt.serial.c_str(), opt.address.c_str(), opt.sensor.width, opt.sensor.height, opt.frame_rate_hz,
                opt.gvsp_loss_ratio);
    std::printf("  point sphered at it with camera.backend: aravis, camera.device: \"%s\"\n", opt.address.c_str());
    std::printf("  (or camera.device: \"%s\"); arv-viewer-0.8 lists it as Aravis-Fake-%s\n", opt.serial.c_str(),
                opt.serial.c_str());
    std::fflush(stdout);

    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    const auto start = std::chrono::steady_clock::now();
    auto next_stats = start + std::chrono::duration<double>(stats_interval_s);
    while (!g_stop.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const auto now = std::chrono::steady_clock::now();
      if (duration_s > 0 && now - start >= std::chrono::duration<double>(duration_s)) break;
      if (stats_interval_s > 0 && now >= next_stats) {
        const auto regs = cam.registers();
        std::printf("frames sent %llu, region %ux%u+%u+%u, exposure %u us, acquiring %s\n",
                    static_cast<unsigned long long>(cam.frames_filled()), regs.width, regs.height, regs.x_offset,
                    regs.y_offset, regs.exposure_us, regs.acquisition != 0 ? "yes" : "no");
        std::fflush(stdout);
        next_stats += std::chrono::duration<double>(stats_interval_s);
      }
    }
    std::printf("stopping after %llu frames\n", static_cast<unsigned long long>(cam.frames_filled()));
    return 0;
  } catch (const sphered::ConfigError& e) {
    std::fprintf(stderr, "sphered-fake-camera: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sphered-fake-camera: %s\n", e.what());
    return 1;
  }
}
