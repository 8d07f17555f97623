#include "app/daemon.hpp"
#include "capture/frame_source_factory.hpp"

#include <pthread.h>
#include <signal.h>
#include <time.h>

#include <algorithm>
#include <csignal>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include "app/frame_saver.hpp"
#include "app/status_page.hpp"
#include "io/jsonl_writer.hpp"
#include "measure/pipeline.hpp"
#include "measure/zernike.hpp"
#include "modbus/server.hpp"
#include "registration/registration_config.hpp"
#include "app/registration_capture.hpp"
#include "runtime/notify.hpp"
#include "runtime/runtime.hpp"

namespace sphered {

namespace {

volatile std::sig_atomic_t g_signal = 0;
volatile std::sig_atomic_t g_reload = 0;  // SIGHUP: reload the configuration
// SIGUSR1: log a stats line now (and, with output.save_frames, write its ring)
volatile std::sig_atomic_t g_report = 0;

extern "C" void on_stop_signal(int sig) { g_signal = sig; }
extern "C" void on_reload_signal(int) { g_reload = 1; }
extern "C" void on_report_signal(int) { g_report = 1; }

void set_stop_signals_blocked(bool blocked) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  sigaddset(&set, SIGUSR1);
  pthread_sigmask(blocked ? SIG_BLOCK : SIG_UNBLOCK, &set, nullptr);
}

void install_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  // The handlers only set flags; the main loop does the work (nothing in a
  // reload is async-signal-safe).
  struct sigaction hup {};
  hup.sa_handler = on_reload_signal;
  sigemptyset(&hup.sa_mask);
  sigaction(SIGHUP, &hup, nullptr);
  struct sigaction usr1 {};
  usr1.sa_handler = on_report_signal;
  sigemptyset(&usr1.sa_mask);
  sigaction(SIGUSR1, &usr1, nullptr);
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
  return fmt::format("{:.1f} fps, {} measured, {} dropped; last error: {}{}", fps, s.frames_measured, s.frames_dropped,
                     to_string(s.error), s.last_error_text.empty() ? "" : " (" + s.last_error_text + ")");
}

// Each top-level section of a config text as YAML, to tell which sections a
// reload changes. modbus.allow / modbus.write_allow and the output.* keys are
// split out because they change live while the rest of their section does not.
std::map<std::string, std::string> section_texts(const std::string& text) {
  std::map<std::string, std::string> out;
  const YAML::Node doc = YAML::Load(text);
  if (!doc.IsMap()) return out;
  for (const auto& kv : doc) {
    const std::string key = kv.first.as<std::string>();
    if ((key == "modbus" || key == "output") && kv.second.IsMap()) {
      YAML::Node rest = YAML::Clone(kv.second);
      for (const auto& sub : kv.second) {
        const std::string k = sub.first.as<std::string>();
        if (key == "output" || k == "allow" || k == "write_allow") {
          out[key + "." + k] = YAML::Dump(sub.second);
          rest.remove(k);
        }
      }
      out[key] = YAML::Dump(rest);
    } else {
      out[key] = YAML::Dump(kv.second);
    }
  }
  return out;
}

bool same_calibration(const CameraModel& a, const CameraModel& b) {
  return a.fx == b.fx && a.fy == b.fy && a.cx == b.cx && a.cy == b.cy && a.dist == b.dist &&
         a.image_size == b.image_size;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// What can change while running, and what only at the next start.
// output.save_frames and http own threads, folders and sockets set up at start;
// output.registration_capture's pose and measurement files are opened at start
// and written by the Modbus thread's capture handler.
bool needs_restart(const std::string& section) {
  return section == "camera" || section == "modbus" || section == "http" || section == "output.save_frames" ||
         section == "output.registration_capture";
}

}  // namespace

std::string format_stats(const RuntimeReport& r) {
  const StatusSnapshot& s = r.status;
  std::string kinds;
  for (const auto& [kind, n] : r.camera_errors_by_kind)
    kinds += fmt::format("{}{}:{}", kinds.empty() ? "" : ",", kind, n);
  return fmt::format(
      "fps={:.2f} received={} measured={} dropped={} incomplete={} corrupt={} camera_errors={} reconnects={} "
      "skipped={} proc_ms_last={:.3f} proc_ms_mean={:.3f} proc_ms_max={:.3f} latency_ms_p50={:.3f} "
      "latency_ms_p99={:.3f} latency_ms_max={:.3f} cpu_pct={:.1f} rss_mb={:.1f} max_rss_mb={:.1f} interval_s={:.1f} "
      "error={} camera_error_kinds={} output_write_errors={}",
      r.fps, s.frames_received, s.frames_measured, s.frames_dropped, s.frames_incomplete, s.frames_corrupt,
      s.camera_errors, s.reconnects, r.skipped, s.processing_ms_last, s.processing_ms_mean, s.processing_ms_max,
      r.latency_ms_p50, r.latency_ms_p99, r.latency_ms_max, r.cpu_pct, r.rss_mb, r.max_rss_mb, r.interval_s,
      to_string(s.error), kinds.empty() ? "none" : kinds, s.output_write_errors);
}

RuntimeOptions runtime_options(const Config& cfg) {
  RuntimeOptions o;
  o.frame_timeout_ms = cfg.camera.frame_timeout_ms;
  o.reopen_after_ms = cfg.camera.reopen_after_ms;
  o.expected_spheres = cfg.pipeline.expected_spheres;
  o.jsonl = cfg.output.jsonl;
  o.jsonl_rotation = jsonl_rotation(cfg.output);
  o.publish_frames = cfg.http.enabled || cfg.output.save_frames.enabled;
  return o;
}

JsonlRotation jsonl_rotation(const OutputConfig& out) {
  JsonlRotation r;
  r.max_bytes = static_cast<std::uint64_t>(out.jsonl_max_mb * 1024.0 * 1024.0);
  r.keep = out.jsonl_keep;
  return r;
}

namespace {

// The measurement thread's function: the pipeline (which ends with the
// targets' identification and poses), then the base frame. Built on the main
// thread at start and at each reload; the Pipeline inside is only ever used by
// the measurement thread.
MeasureFn make_measure(const Config& cfg, bool collect_edges) {
  auto pipeline = std::make_shared<Pipeline>(cfg.calibration, cfg.pipeline);
  pipeline->set_collect_edges(collect_edges);  // the status page draws the edge points
  return [pipeline, reg = cfg.registration](const Frame& f) {
    Measurement m = pipeline->measure(f);
    registration::to_base_frame(reg, m);  // no-op without registration:
    return m;
  };
}

// What a reload compares and applies, all read before anything changes: a
// file that does not load, or whose text (or the running one) does not split
// into sections, changes nothing.
struct ReloadInput {
  Config next;
  std::map<std::string, std::string> old_sections, new_sections;
};

std::optional<ReloadInput> read_reload(const Config& running) {
  const std::string& path = running.source_path;
  spdlog::info("reload: reading {}", path);
  ReloadInput in;
  try {
    in.next = load_config(path);
    resolve_sim_radius(in.next.camera, in.next.pipeline.radius_mm);
    in.old_sections = section_texts(running.source_text);
    in.new_sections = section_texts(in.next.source_text);
  } catch (const std::exception& e) {
    spdlog::error("reload: {}: {}; keeping the running configuration", path, e.what());
    return std::nullopt;
  }
  return in;
}

// The sections whose text differs, added or removed, so the log can name
// exactly what a reload did. A calibration_file whose contents changed under
// the same key text counts too: the text alone would miss it.
std::vector<std::string> changed_sections(const std::map<std::string, std::string>& old_s,
                                          const std::map<std::string, std::string>& new_s, bool cal_changed) {
  std::vector<std::string> changed;
  for (const auto& [k, v] : new_s)
    if (const auto it = old_s.find(k); it == old_s.end() || it->second != v) changed.push_back(k);
  for (const auto& [k, v] : old_s)
    if (!new_s.count(k)) changed.push_back(k);
  if (cal_changed && std::find(changed.begin(), changed.end(), "calibration") == changed.end())
    changed.push_back("calibration (file contents)");
  return changed;
}

// The text the next reload compares against: new for what was applied, old
// for what still waits for a restart, so a section that needs a restart is
// named again at every reload until the daemon restarts.
YAML::Node text_after_reload(const std::string& next_text, const std::string& running_text,
                             const std::vector<std::string>& restart) {
  YAML::Node merged = YAML::Load(next_text);
  const YAML::Node old_doc = YAML::Load(running_text);
  for (const auto& k : restart) {
    if (const auto dot = k.find('.'); dot != std::string::npos) {  // output.save_frames: one key of a live section
      const std::string sec = k.substr(0, dot), sub = k.substr(dot + 1);
      if (old_doc[sec] && old_doc[sec].IsMap() && old_doc[sec][sub])
        merged[sec][sub] = YAML::Clone(old_doc[sec][sub]);
      else if (merged[sec] && merged[sec].IsMap())
        merged[sec].remove(sub);
      continue;
    }
    YAML::Node keep_live;  // modbus: the allow lists were applied, keep their new text
    const bool has_live = k == "modbus" && merged[k] && merged[k].IsMap();
    if (has_live) keep_live = YAML::Clone(merged[k]);
    if (old_doc[k])
      merged[k] = YAML::Clone(old_doc[k]);
    else
      merged.remove(k);
    if (has_live) {
      for (const char* live : {"allow", "write_allow"}) {
        if (keep_live[live])
          merged[k][live] = keep_live[live];
        else if (merged[k] && merged[k].IsMap())
          merged[k].remove(live);
      }
    }
  }
  return merged;
}

// Measurement: a new Pipeline (thresholds, geometry, calibration, targets)
// is built here and handed to the measurement thread, which switches
// between frames; tracking starts again from a full search and the targets'
// running scale errors start again. The registration goes with it: the
// same measure function applies the new one from the same frame on.
RuntimeUpdate measurement_update(const Config& next, Config& running) {
  RuntimeUpdate u;
  u.expected_spheres = next.pipeline.expected_spheres;
  u.measure = make_measure(next, running.http.enabled);
  running.calibration = next.calibration;
  running.pipeline = next.pipeline;
  running.registration = next.registration;
  return u;
}

// Outputs: a new output.jsonl path is opened here first, so a path that
// cannot be opened rejects only that change (and `merged` keeps the old path,
// so the next reload tries the new one again).
void output_update(const Config& next, Config& running, RuntimeUpdate& u, YAML::Node& merged) {
  if (next.output.jsonl != running.output.jsonl) {
    try {
      u.replace_jsonl = true;
      if (!next.output.jsonl.empty())
        u.jsonl = std::make_unique<JsonlWriter>(next.output.jsonl, jsonl_rotation(next.output));
      spdlog::info("reload: output.jsonl now '{}'", next.output.jsonl);
      running.output.jsonl = next.output.jsonl;
    } catch (const std::exception& e) {
      u.replace_jsonl = false;
      u.jsonl.reset();
      spdlog::error("reload: {}; keeping output.jsonl '{}'", e.what(), running.output.jsonl);
      merged["output"]["jsonl"] = running.output.jsonl;
    }
  }
  running.output.jsonl_max_mb = next.output.jsonl_max_mb;
  running.output.jsonl_keep = next.output.jsonl_keep;
  running.output.stats_interval_s = next.output.stats_interval_s;
  u.jsonl_rotation = jsonl_rotation(running.output);
}

// The parts that change in place on this thread, with no hand-over to the
// measurement thread: the Modbus access lists and the log level (unless the
// command line fixed it, which wins over any file).
void apply_access_and_log_level(const Config& next, Config& running, ModbusServer* modbus, bool log_level_from_args) {
  if (modbus) modbus->set_access(next.modbus.allow, next.modbus.write_allow);
  running.modbus.allow = next.modbus.allow;
  running.modbus.write_allow = next.modbus.write_allow;
  if (!log_level_from_args && next.log_level != running.log_level) {
    spdlog::set_level(spdlog::level::from_str(next.log_level));
    running.log_level = next.log_level;
  }
}

// An operator who sent SIGHUP has only the log to tell what took effect:
// what was applied (and what that means for targets and registration), and
// what keeps its old value until a restart.
void log_reload_result(const Config& running, const std::vector<std::string>& applied,
                       const std::vector<std::string>& restart, bool cal_changed) {
  spdlog::info("reload: applied {}", applied.empty() ? std::string("nothing") : join(applied));
  if (std::find(applied.begin(), applied.end(), "targets") != applied.end()) {
    std::vector<std::string> names;
    for (const auto& t : running.pipeline.targets) names.push_back(t.name);
    spdlog::info("reload: targets now {}", names.empty() ? std::string("none") : join(names));
  }
  if (std::find(applied.begin(), applied.end(), "registration") != applied.end())
    spdlog::info("reload: registration {}", running.registration.enabled
                                                ? std::string("applied: spheres and targets in the robot base frame")
                                                : std::string("removed: camera frame only"));
  if (cal_changed && running.camera.backend == Backend::sim)
    spdlog::warn("reload: the simulator keeps rendering with the calibration it started with");
  if (!restart.empty())
    spdlog::warn("reload: {} changed: needs a restart (systemctl restart sphered); running with the old values",
                 join(restart));
}

// SIGHUP. `running` is the configuration in effect; on success its live parts
// are replaced, the parts that need a restart keep their running values (and
// running.source_text keeps their old text, so the next reload names them
// again). A bad file changes nothing.
void reload_config(Config& running, Runtime& runtime, ModbusServer* modbus, bool log_level_from_args) {
  const std::optional<ReloadInput> in = read_reload(running);
  if (!in) return;
  const Config& next = in->next;
  const bool cal_changed = !same_calibration(running.calibration, next.calibration);
  const std::vector<std::string> changed = changed_sections(in->old_sections, in->new_sections, cal_changed);
  if (changed.empty()) {
    spdlog::info("reload: {} unchanged", running.source_path);
    return;
  }
  std::vector<std::string> applied, restart;
  for (const auto& k : changed) (needs_restart(k) ? restart : applied).push_back(k);

  YAML::Node merged = text_after_reload(next.source_text, running.source_text, restart);
  RuntimeUpdate u = measurement_update(next, running);
  output_update(next, running, u, merged);
  runtime.update(std::move(u));
  apply_access_and_log_level(next, running, modbus, log_level_from_args);
  running.source_text = YAML::Dump(merged);
  log_reload_result(running, applied, restart, cal_changed);
}

// Before any thread exists: the handlers only set flags (cleared here) that
// the main loop reads, and worker threads inherit the blocked mask, so only
// the main loop ever takes SIGTERM/SIGINT (and no worker's system call sees a
// stray EINTR from it).
void prepare_signals() {
  g_signal = 0;
  g_reload = 0;
  g_report = 0;
  install_handlers();
  set_stop_signals_blocked(true);
}

// The services around the measurement runtime, each only when configured.
// Their order of declaration is their order of destruction in reverse.
struct Services {
  // Live registration capture: the Modbus poll thread records robot pose + result pairs.
  std::shared_ptr<RegistrationCapture> capture;
  std::unique_ptr<ModbusServer> modbus;
  std::unique_ptr<FrameSaver> saver;
  std::unique_ptr<HttpServer> http;
};

// The pose recorder is wired in before the server starts, so no capture
// request can arrive without it.
std::unique_ptr<ModbusServer> start_modbus(const Config& cfg, ResultStore& results, StatusBoard& status,
                                           MeasurementControl& control,
                                           const std::shared_ptr<RegistrationCapture>& capture) {
  auto modbus = std::make_unique<ModbusServer>(cfg.modbus, results, status, control);
  if (capture)
    modbus->set_pose_recorder(
        [capture](const modbus::RobotPoseSample& p, const PublishedResult& r) { return capture->record(p, r); });
  modbus->start();
  spdlog::info("modbus: listening on {}:{}", cfg.modbus.listen, modbus->port());
  return modbus;
}

// Everything that serves results, started before the runtime produces any.
// `config` is the caller's configuration, `cfg` the running copy.
Services start_services(const Config& config, const Config& cfg, ResultStore& results, StatusBoard& status,
                        MeasurementControl& control, Runtime& runtime) {
  Services s;
  if (!cfg.output.registration_capture.empty())
    s.capture = std::make_shared<RegistrationCapture>(cfg.output.registration_capture);
  if (cfg.modbus.enabled) s.modbus = start_modbus(cfg, results, status, control, s.capture);
  if (cfg.output.save_frames.enabled) {
    s.saver = std::make_unique<FrameSaver>(cfg.output.save_frames, results);
    s.saver->start();
  }
  // The page keeps pointers into the configuration it is given: the caller's,
  // which no reload touches (cfg is rewritten by reload_config on this thread
  // while the HTTP workers read). It shows the start-up configuration.
  if (cfg.http.enabled) s.http = start_status_page(config, results, status, runtime, s.modbus.get());
  return s;
}

// The main thread's duties once everything runs: the signal flags, the fps,
// readiness, the watchdog, the systemd status text and the stats lines. One
// 50 ms tick serves them all, so none needs a thread or a timer of its own,
// and none of them ever runs in a signal handler.
class MainLoop {
 public:
  MainLoop(Config& cfg, const DaemonOptions& dopts, Runtime& runtime, StatusBoard& status, ServiceNotifier& notifier,
           const Services& services)
      : cfg_(cfg),
        dopts_(dopts),
        runtime_(runtime),
        status_(status),
        notifier_(notifier),
        modbus_(services.modbus.get()),
        saver_(services.saver.get()),
        wd_ns_(notifier.watchdog_interval().count() * 1000),
        stats_ns_(std::int64_t{cfg.output.stats_interval_s} * 1'000'000'000),
        t_start_(now_monotonic_ns()),
        last_stats_(t_start_),
        last_fps_(t_start_) {}

  // Until SIGTERM or SIGINT.
  void run() {
    spdlog::info("sphered running (camera {}, watchdog {}, moment loop {})", runtime_.source().describe(),
                 wd_ns_ ? fmt::format("{} ms", wd_ns_ / 1'000'000) : std::string("off"), zernike::moment_loop());
    while (g_signal == 0) {
      sleep_ms(50);
      if (g_signal != 0) break;
      const std::int64_t now = now_monotonic_ns();
      if (g_reload) {
        g_reload = 0;
        reload();
      }
      if (g_report) {
        g_report = 0;
        report();
      }
      update_fps(now);
      check_ready(now);
      feed_watchdog(now);
      publish_status(now);
      log_stats(now);
    }
  }

 private:
  // SIGHUP. systemd is told a reload is under way (RELOADING=1, then READY=1)
  // so `systemctl reload` waits for it to end.
  void reload() {
    if (cfg_.source_path.empty() || cfg_.source_path == "<config>") {
      spdlog::warn("reload: no configuration file to re-read");
      return;
    }
    notifier_.reloading();
    reload_config(cfg_, runtime_, modbus_, dopts_.log_level_from_args);
    stats_ns_ = std::int64_t{cfg_.output.stats_interval_s} * 1'000'000'000;
    notifier_.ready("reloaded; " + status_line(status_.snapshot(), fps_));
  }

  // SIGUSR1: the numbers now, without waiting for the next stats line, and
  // the frames that led up to them (output.save_frames).
  void report() {
    spdlog::info("stats (SIGUSR1): {}", format_stats(runtime_.report(false)));
    spdlog::info("stats (SIGUSR1, since start): {}", format_stats(runtime_.report_total()));
    if (saver_) saver_->request_save("SIGUSR1");
  }

  // The published-result rate over the last second: what the status line, the
  // page and the systemd status show.
  void update_fps(std::int64_t now) {
    if (now - last_fps_ < 1'000'000'000) return;
    const std::uint64_t p = runtime_.results_published();
    fps_ = static_cast<double>(p - fps_published_) * 1e9 / static_cast<double>(now - last_fps_);
    fps_published_ = p;
    last_fps_ = now;
    status_.set_fps(fps_);
  }

  // READY=1 only once a frame has been measured: a daemon that cannot see its
  // camera must not look started to systemd (or to what is ordered after it).
  void check_ready(std::int64_t now) {
    if (ready_ || !runtime_.first_frame_seen() || runtime_.last_processed_ns() <= 0) return;
    ready_ = true;
    notifier_.ready("first frame received; " + status_line(status_.snapshot(), fps_));
    spdlog::info("ready: first frame {:.2f} s after start", static_cast<double>(now - t_start_) / 1e9);
    last_status_ = now;
  }

  // WATCHDOG=1 only while frames are being processed, so systemd restarts a
  // daemon whose measurement has stalled, not only one whose main loop has.
  void feed_watchdog(std::int64_t now) {
    if (wd_ns_ <= 0 || !ready_ || now - last_ping_ < wd_ns_ / 2) return;
    const std::int64_t processed = runtime_.last_processed_ns();
    if (processed > 0 && now - processed < wd_ns_) {
      notifier_.watchdog();
      last_ping_ = now;
      if (withholding_) spdlog::info("watchdog: frames flowing again, pinging");
      withholding_ = false;
    } else if (!withholding_) {
      withholding_ = true;
      spdlog::warn("watchdog: no frame processed for {} ms, withholding WATCHDOG=1",
                   processed > 0 ? (now - processed) / 1'000'000 : -1);
    }
  }

  // The one-line state `systemctl status` shows, every 2 s, sent only when its
  // text changed.
  void publish_status(std::int64_t now) {
    if (now - last_status_ < 2'000'000'000) return;
    last_status_ = now;
    const std::string text = ready_ ? status_line(status_.snapshot(), fps_)
                                    : "waiting for the first frame from " + runtime_.source().describe();
    if (text != last_status_text_) {
      notifier_.status(text);
      last_status_text_ = text;
    }
  }

  // The periodic stats line (output.stats_interval_s; 0 = off): the journal's
  // record of how the daemon ran.
  void log_stats(std::int64_t now) {
    if (stats_ns_ <= 0 || now - last_stats_ < stats_ns_) return;
    last_stats_ = now;
    spdlog::info("stats: {}", format_stats(runtime_.report(true)));
  }

  Config& cfg_;
  const DaemonOptions& dopts_;
  Runtime& runtime_;
  StatusBoard& status_;
  ServiceNotifier& notifier_;
  ModbusServer* modbus_;
  FrameSaver* saver_;
  const std::int64_t wd_ns_;
  std::int64_t stats_ns_;
  const std::int64_t t_start_;
  std::int64_t last_ping_ = 0, last_stats_, last_fps_, last_status_ = 0;
  std::uint64_t fps_published_ = 0;
  double fps_ = 0;
  bool ready_ = false, withholding_ = false;
  std::string last_status_text_;
};

// The page first (it calls into the runtime), then the runtime, then the
// saver and Modbus, which only read the result store; the final stats line
// last, so it counts every frame.
void shut_down(Services& s, Runtime& runtime, ServiceNotifier& notifier) {
  spdlog::info("stopping ({})", g_signal == SIGINT ? "SIGINT" : "SIGTERM");
  notifier.stopping();
  if (s.http) s.http->stop();
  runtime.stop();
  if (s.saver) s.saver->stop();
  if (s.modbus) s.modbus->stop();
  spdlog::info("final stats: {}", format_stats(runtime.report_total()));
}

}  // namespace

int run_daemon(const Config& config, const DaemonOptions& dopts) {
  Config cfg = config;
  if (cfg.source_text.empty()) cfg.source_text = "{}";
  resolve_sim_radius(cfg.camera, cfg.pipeline.radius_mm);
  prepare_signals();

  ResultStore results;
  StatusBoard status;
  MeasurementControl control;
  Runtime runtime(runtime_options(cfg), make_frame_source(cfg.camera), results, status, control,
                  make_measure(cfg, cfg.http.enabled));
  Services services = start_services(config, cfg, results, status, control, runtime);
  runtime.start();
  ServiceNotifier notifier;
  set_stop_signals_blocked(false);

  MainLoop loop(cfg, dopts, runtime, status, notifier, services);
  loop.run();
  shut_down(services, runtime, notifier);
  return 0;
}

}  // namespace sphered
