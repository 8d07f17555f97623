#pragma once
// The live daemon: `sphered --config FILE`.
//
// Threads: the calling thread becomes the main loop (signal flag, sd_notify
// READY/WATCHDOG/STATUS, fps, the periodic stats line); Runtime adds the
// capture and measurement threads; the Modbus server (modbus.enabled) its
// poll thread.
//
// SIGTERM / SIGINT only set a flag (async-signal-safe); the main loop sees it
// within 50 ms and stops everything. READY=1 is sent once the first frame has
// gone through the pipeline; WATCHDOG=1 every half watchdog interval, but only
// while a frame was processed within the last interval, so systemd restarts a
// daemon whose camera stopped delivering.
//
// Stats lines (info level; key=value so tools can parse them):
//   stats: fps=.. received=.. measured=.. dropped=.. incomplete=.. corrupt=..
//          camera_errors=.. reconnects=.. skipped=.. proc_ms_last=.. proc_ms_mean=..
//          proc_ms_max=.. latency_ms_p50=.. latency_ms_p99=.. latency_ms_max=..
//          cpu_pct=.. rss_mb=.. max_rss_mb=.. interval_s=.. error=..
//          camera_error_kinds=kind:n,kind:n (or none)
// every output.stats_interval_s (interval figures: fps, cpu, latency), and
// one `final stats:` line with the same keys over the whole run at exit.
#include "app/config.hpp"
#include "runtime/runtime.hpp"

namespace sphered {

struct DaemonOptions {
  bool log_level_from_args = false;  // --log-level given: a reload keeps it
};

// SIGHUP re-reads cfg.source_path (see reload in daemon.cpp and
// docs/operation.md): the measurement (thresholds, geometry, calibration,
// sphere.expected_count), output.*, modbus.allow / write_allow and log_level
// change live; camera.* and the other modbus.* keys need a restart and are
// named in the log; a file that does not validate changes nothing. SIGUSR1
// logs a stats line (interval so far and since start) and changes nothing.
//
// Runs until SIGTERM/SIGINT. Returns the exit code (0 = clean stop). Throws
// StartupError when something needed cannot be had (camera configuration,
// Modbus port, output file).
int run_daemon(const Config& cfg, const DaemonOptions& opts = {});

// output.jsonl_max_mb / output.jsonl_keep as the writer takes them.
JsonlRotation jsonl_rotation(const OutputConfig& out);

// The runtime's settings out of the configuration.
RuntimeOptions runtime_options(const Config& cfg);

// The stats line body (without the "stats: " prefix) for a report.
std::string format_stats(const RuntimeReport& r);

}  // namespace sphered
