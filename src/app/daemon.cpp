#include "app/daemon.hpp"
#include "capture/frame_source_factory.hpp"

#include <pthread.h>
#include <signal.h>
#include <time.h>

#include <csignal>
#include <memory>

#include <spdlog/spdlog.h>

#include "app/frame_saver.hpp"
#include "app/status_page.hpp"
#include "measure/pipeline.hpp"
#include "measure/zernike.hpp"
#include "modbus/server.hpp"
#include "runtime/notify.hpp"
#include "runtime/runtime.hpp"

namespace sphered {

namespace {

volatile std::sig_atomic_t g_signal = 0;
volatile std::sig_atomic_t g_save_request = 0;  // SIGUSR1: output.save_frames writes its ring

extern "C" void on_stop_signal(int sig) { g_signal = sig; }
extern "C" void on_save_signal(int) { g_save_request = 1; }

void set_stop_signals_blocked(bool blocked) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGUSR1);
  pthread_sigmask(blocked ? SIG_BLOCK : SIG_UNBLOCK, &set, nullptr);
}

void install_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  struct sigaction save {};
  save.sa_handler = on_save_signal;
  sigemptyset(&save.sa_mask);
  sigaction(SIGUSR1, &save, nullptr);
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  sigaction(SIGPIPE, &ign, nullptr);  // a closed stdout (output.jsonl: "-") is an error value, not death
}

void sleep_ms(int ms) {
  timespec ts{0, ms * 1'000'000L};
  nanosleep(&ts, nullptr);  // a signal ends it early, which is what we want
}

std::string status_line(const StatusSnapshot& s, double fps) {
  return fmt::format("{:.1f} fps, {} measured, {} dropped; last error: {}{}", fps, s.frames_measured,
                     s.frames_dropped, to_string(s.error), s.last_error_text.empty() ? "" : " (" + s.last_error_text + ")");
}

}  // namespace

std::string format_stats(const RuntimeReport& r) {
  const StatusSnapshot& s = r.status;
  std::string kinds;
  for (const auto& [kind, n] : r.camera_errors_by_kind) kinds += fmt::format("{}{}:{}", kinds.empty() ? "" : ",", kind, n);
  return fmt::format(
      "fps={:.2f} received={} measured={} dropped={} incomplete={} corrupt={} camera_errors={} reconnects={} "
      "skipped={} proc_ms_last={:.3f} proc_ms_mean={:.3f} proc_ms_max={:.3f} latency_ms_p50={:.3f} "
      "latency_ms_p99={:.3f} latency_ms_max={:.3f} cpu_pct={:.1f} rss_mb={:.1f} max_rss_mb={:.1f} interval_s={:.1f} "
      "error={} camera_error_kinds={}",
      r.fps, s.frames_received, s.frames_measured, s.frames_dropped, s.frames_incomplete, s.frames_corrupt,
      s.camera_errors, s.reconnects, r.skipped, s.processing_ms_last, s.processing_ms_mean,
      s.processing_ms_max, r.latency_ms_p50, r.latency_ms_p99, r.latency_ms_max, r.cpu_pct, r.rss_mb, r.max_rss_mb,
      r.interval_s, to_string(s.error), kinds.empty() ? "none" : kinds);
}

RuntimeOptions runtime_options(const Config& cfg) {
  RuntimeOptions o;
  o.frame_timeout_ms = cfg.camera.frame_timeout_ms;
  o.reopen_after_ms = cfg.camera.reopen_after_ms;
  o.expected_spheres = cfg.pipeline.expected_spheres;
  o.jsonl = cfg.output.jsonl;
  o.publish_frames = cfg.http.enabled || cfg.output.save_frames.enabled;
  return o;
}

int run_daemon(const Config& config) {
  Config cfg = config;
  resolve_sim_radius(cfg.camera, cfg.pipeline.radius_mm);
  g_signal = 0;
  install_handlers();
  // Worker threads inherit this mask, so only the main loop ever takes
  // SIGTERM/SIGINT (and no worker's system call sees a stray EINTR from it).
  set_stop_signals_blocked(true);

  ResultStore results;
  StatusBoard status;
  MeasurementControl control;
  auto pipeline = std::make_shared<Pipeline>(cfg.calibration, cfg.pipeline);
  pipeline->set_collect_edges(cfg.http.enabled);  // the status page draws the edge points
  Runtime runtime(runtime_options(cfg), make_frame_source(cfg.camera), results, status, control,
                  [pipeline](const Frame& f) { return pipeline->measure(f); });
  std::unique_ptr<ModbusServer> modbus;
  if (cfg.modbus.enabled) {
    modbus = std::make_unique<ModbusServer>(cfg.modbus, results, status, control);
    modbus->start();
    spdlog::info("modbus: listening on {}:{}", cfg.modbus.listen, modbus->port());
  }
  std::unique_ptr<FrameSaver> saver;
  if (cfg.output.save_frames.enabled) {
    saver = std::make_unique<FrameSaver>(cfg.output.save_frames, results);
    saver->start();
  }
  std::unique_ptr<HttpServer> http;
  if (cfg.http.enabled) http = start_status_page(cfg, results, status, runtime, modbus.get());
  runtime.start();
  ServiceNotifier notifier;
  set_stop_signals_blocked(false);

  const std::int64_t wd_ns = notifier.watchdog_interval().count() * 1000;
  const std::int64_t stats_ns = std::int64_t{cfg.output.stats_interval_s} * 1'000'000'000;
  const std::int64_t t_start = now_monotonic_ns();
  std::int64_t last_ping = 0, last_stats = t_start, last_fps = t_start, last_status = 0;
  std::uint64_t fps_published = 0;
  double fps = 0;
  bool ready = false, withholding = false;
  std::string last_status_text;
  spdlog::info("sphered running (camera {}, watchdog {}, moment loop {})", runtime.source().describe(),
               wd_ns ? fmt::format("{} ms", wd_ns / 1'000'000) : std::string("off"), zernike::moment_loop());

  while (g_signal == 0) {
    sleep_ms(50);
    if (g_signal != 0) break;
    const std::int64_t now = now_monotonic_ns();
    if (g_save_request != 0) {
      g_save_request = 0;
      if (saver) saver->request_save("SIGUSR1");
      else spdlog::warn("SIGUSR1: output.save_frames is not enabled, nothing to save");
    }

    if (now - last_fps >= 1'000'000'000) {
      const std::uint64_t p = runtime.results_published();
      fps = static_cast<double>(p - fps_published) * 1e9 / static_cast<double>(now - last_fps);
      fps_published = p;
      last_fps = now;
      status.set_fps(fps);
    }
    if (!ready && runtime.first_frame_seen() && runtime.last_processed_ns() > 0) {
      ready = true;
      notifier.ready("first frame received; " + status_line(status.snapshot(), fps));
      spdlog::info("ready: first frame {:.2f} s after start", static_cast<double>(now - t_start) / 1e9);
      last_status = now;
    }
    if (wd_ns > 0 && ready && now - last_ping >= wd_ns / 2) {
      const std::int64_t processed = runtime.last_processed_ns();
      if (processed > 0 && now - processed < wd_ns) {
        notifier.watchdog();
        last_ping = now;
        if (withholding) spdlog::info("watchdog: frames flowing again, pinging");
        withholding = false;
      } else if (!withholding) {
        withholding = true;
        spdlog::warn("watchdog: no frame processed for {} ms, withholding WATCHDOG=1",
                     processed > 0 ? (now - processed) / 1'000'000 : -1);
      }
    }
    if (now - last_status >= 2'000'000'000) {
      last_status = now;
      const std::string text =
          ready ? status_line(status.snapshot(), fps) : "waiting for the first frame from " + runtime.source().describe();
      if (text != last_status_text) {
        notifier.status(text);
        last_status_text = text;
      }
    }
    if (stats_ns > 0 && now - last_stats >= stats_ns) {
      last_stats = now;
      spdlog::info("stats: {}", format_stats(runtime.report(true)));
    }
  }
  spdlog::info("stopping ({})", g_signal == SIGINT ? "SIGINT" : "SIGTERM");
  notifier.stopping();
  if (http) http->stop();
  runtime.stop();
  if (saver) saver->stop();
  if (modbus) modbus->stop();
  spdlog::info("final stats: {}", format_stats(runtime.report_total()));
  return 0;
}

}  // namespace sphered
