// sphered: argument parsing, configuration, logging set-up; the work is in
// run_daemon() (live) and run_replay() (offline). Exit codes: 0 clean,
// 1 start-up failure, 2 bad arguments or configuration.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include <sys/stat.h>

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "sphered/capture/frame_source.hpp"
#include "capture/frame_source_factory.hpp"
#include "app/config.hpp"
#include "sphered/error.hpp"
#include "app/replay.hpp"
#include "app/teach.hpp"
#include "targets/target_spec.hpp"
#include "app/daemon.hpp"
#include "modbus/register_map.hpp"
#include "sphered/version.hpp"

namespace {

constexpr const char* kDefaultConfig = "/etc/sphered/sphered.yaml";

// Kept in step with man/sphered.1 (tests/package/test_manpages.py checks that
// both name every option).
void usage(std::FILE* out) {
  std::fprintf(out,
               "usage: sphered [--config FILE] [--log-level LEVEL] [--check-config]\n"
               "       sphered --replay DIR [--output FILE] [--annotate OUTDIR] [--config FILE] [--log-level LEVEL]\n"
               "       sphered --teach-target NAME --replay DIR [--output FILE] [--config FILE]\n"
               "       sphered --register-map csv|json\n"
               "       sphered --version | --help\n"
               "\n"
               "Measures reference spheres with a calibrated camera and serves the results over\n"
               "Modbus TCP (live daemon), or measures saved images (--replay).\n"
               "\n"
               "options:\n"
               "  -c, --config FILE      configuration (default %s)\n"
               "      --log-level LEVEL  trace | debug | info | warn | error (overrides log_level)\n"
               "      --check-config     validate the configuration and exit (0 = valid, 2 = not)\n"
               "      --replay DIR       measure the images in DIR offline, JSON Lines out\n"
               "  -o, --output FILE      replay / teach output (default: stdout)\n"
               "      --annotate OUTDIR  replay: also write one annotated PNG per frame to OUTDIR\n"
               "      --teach-target NAME  with --replay: write target NAME's geometry (targets: entry)\n"
               "                         from the averaged frames of DIR, with its scatter\n"
               "      --register-map FMT print the Modbus register map as csv or json (PLC tag import)\n"
               "  -V, --version          print the version and exit\n"
               "  -h, --help             print this text and exit\n"
               "  a value may also follow '=', e.g. --config=FILE\n"
               "\n"
               "exit codes:\n"
               "  0  clean stop (signal), replay completed, --check-config: valid\n"
               "  1  start-up failure (camera, port, files)\n"
               "  2  bad arguments or configuration (the message names key, value and rule)\n"
               "\n"
               "signals:\n"
               "  SIGTERM, SIGINT  stop within a second, final stats logged, exit 0\n"
               "  SIGHUP           reload the configuration (systemctl reload): thresholds, outputs,\n"
               "                   Modbus allow lists apply live; a bad file is refused and logged\n"
               "  SIGUSR1          log a stats line now; with output.save_frames, also write the ring\n"
               "                   of recent frames\n"
               "  SIGPIPE          ignored (a closed output is counted as an error)\n"
               "\n"
               "files:\n"
               "  /etc/sphered/sphered.yaml            the configuration, sphered.yaml(5)\n"
               "  /etc/sphered/calibration.yaml        this camera's calibration, from sphered-calibrate(1)\n"
               "  /usr/share/sphered/sphered-sim.yaml  the simulator demo configuration\n"
               "  /var/log/sphered/, /var/lib/sphered/  the service's log (output.jsonl) and state folders\n"
               "\n"
               "environment:\n"
               "  NOTIFY_SOCKET, WATCHDOG_USEC  set by systemd: READY=1, STATUS=, WATCHDOG=1\n"
               "  JOURNAL_STREAM                set by systemd: lines carry their priority (<N>), no time stamp\n"
               "  SPHERED_DISABLE_AVX2=1        use the portable SSE/NEON edge loop\n"
               "\n"
               "Logs go to stderr, measurements to stdout or --output. See sphered(1),\n"
               "sphered.yaml(5), sphered-calibrate(1), /usr/share/doc/sphered/docs/bring-up.md.\n",
               kDefaultConfig);
}

struct Args {
  std::string config = kDefaultConfig;
  std::string log_level;
  bool check = false, version = false, help = false;
  std::string replay, output, teach, register_map, annotate;
  bool has_output = false;
};

// Throws std::invalid_argument with a message for the user.
Args parse_args(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    std::string value;
    bool inline_value = false;
    if (auto eq = arg.find('='); arg.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
      inline_value = true;
    }
    const auto take = [&]() -> std::string {
      if (inline_value) return value;
      if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
      return argv[++i];
    };
    const auto flag = [&] {
      if (inline_value) throw std::invalid_argument(arg + " takes no value");
    };
    if (arg == "--config" || arg == "-c")
      a.config = take();
    else if (arg == "--log-level")
      a.log_level = take();
    else if (arg == "--check-config")
      flag(), a.check = true;
    else if (arg == "--version" || arg == "-V")
      flag(), a.version = true;
    else if (arg == "--help" || arg == "-h")
      flag(), a.help = true;
    else if (arg == "--replay")
      a.replay = take();
    else if (arg == "--teach-target")
      a.teach = take();
    else if (arg == "--output" || arg == "-o")
      a.output = take(), a.has_output = true;
    else if (arg == "--register-map") {
      a.register_map = take();
      if (a.register_map != "csv" && a.register_map != "json")
        throw std::invalid_argument("--register-map '" + a.register_map + "': must be csv or json");
    } else if (arg == "--annotate")
      a.annotate = take();
    else
      throw std::invalid_argument("unknown argument '" + arg + "'");
  }
  if (a.has_output && a.replay.empty()) throw std::invalid_argument("--output is only used with --replay");
  if (!a.teach.empty() && a.replay.empty()) throw std::invalid_argument("--teach-target needs --replay DIR");
  if (!a.teach.empty() && !sphered::valid_target_name(a.teach))
    throw std::invalid_argument("--teach-target '" + a.teach +
                                "': a name is 1-64 characters of A-Z, a-z, 0-9, '_' and '-'");
  if (!a.annotate.empty() && a.replay.empty()) throw std::invalid_argument("--annotate is only used with --replay");
  if (a.check && !a.replay.empty()) throw std::invalid_argument("--check-config and --replay exclude each other");
  if (!a.log_level.empty() && spdlog::level::from_str(a.log_level) == spdlog::level::off && a.log_level != "off")
    throw std::invalid_argument("--log-level '" + a.log_level + "': must be trace | debug | info | warn | error");
  return a;
}

// "<N>" in front of a line on a journal stream is read by journald as the
// line's syslog priority (sd-daemon(3)), so `journalctl -p warning` works.
class SyslogPriorityFlag : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    int p = 6;
    switch (msg.level) {
      case spdlog::level::trace:
      case spdlog::level::debug: p = 7; break;
      case spdlog::level::info: p = 6; break;
      case spdlog::level::warn: p = 4; break;
      case spdlog::level::err: p = 3; break;
      case spdlog::level::critical: p = 2; break;
      default: break;
    }
    const char text[4] = {'<', static_cast<char>('0' + p), '>', '\0'};
    dest.append(text, text + 3);
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<SyslogPriorityFlag>(); }
};

// True when stderr is the journal: JOURNAL_STREAM ("device:inode") names the
// stream systemd connected, and stderr is that very stream (not a pipe or
// file a child was given later).
bool stderr_is_journal() {
  const char* js = std::getenv("JOURNAL_STREAM");
  if (!js) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(js, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st {};
  if (fstat(2, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev && static_cast<unsigned long long>(st.st_ino) == ino;
}

void setup_logging(const std::string& level) {
  // stderr only: under systemd it goes to the journal, and stdout stays free
  // for JSON Lines. Colour only on a terminal.
  auto logger = spdlog::stderr_color_mt("sphered");
  spdlog::set_default_logger(logger);
  if (stderr_is_journal()) {
    // journald stamps every line itself and takes the priority from "<N>".
    auto f = std::make_unique<spdlog::pattern_formatter>();
    f->add_flag<SyslogPriorityFlag>('*').set_pattern("%*[%l] %v");
    spdlog::set_formatter(std::move(f));
  } else {
    spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e [%^%l%$] %v");
  }
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  try {
    args = parse_args(argc, argv);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "sphered: %s\n", e.what());
    usage(stderr);
    return 2;
  }
  if (args.help) {
    usage(stdout);
    return 0;
  }
  if (args.version) {
    std::printf("sphered %s\n", sphered::kVersion);
    return 0;
  }
  if (!args.register_map.empty()) {
    const std::string text =
        args.register_map == "csv" ? sphered::modbus::register_map_csv() : sphered::modbus::register_map_json();
    std::fputs(text.c_str(), stdout);
    return std::fflush(stdout) == 0 && !std::ferror(stdout) ? 0 : 1;
  }
  setup_logging(args.log_level.empty() ? "info" : args.log_level);

  sphered::Config cfg;
  try {
    cfg = sphered::load_config(args.config);
    if (args.check) {
      // A backend that is not compiled in is a configuration error too.
      resolve_sim_radius(cfg.camera, cfg.pipeline.radius_mm);
      (void)sphered::make_frame_source(cfg.camera);
      std::printf("%s: configuration valid (camera.backend %s)\n", args.config.c_str(),
                  sphered::enum_name(sphered::kBackendNames, cfg.camera.backend));
      return 0;
    }
  } catch (const sphered::ConfigError& e) {
    spdlog::error("{}: {}", args.config, e.what());
    return 2;
  } catch (const sphered::StartupError& e) {
    spdlog::error("{}: {}", args.config, e.what());
    return 2;
  } catch (const std::exception& e) {
    // Every rule is meant to throw ConfigError; anything else is a reader
    // bug, but still a bad configuration and never an abort.
    spdlog::error("{}: config: cannot be read ({}; a bug: please report the file)", args.config, e.what());
    return 2;
  }
  if (args.log_level.empty()) spdlog::set_level(spdlog::level::from_str(cfg.log_level));

  try {
    if (!args.teach.empty()) {
      sphered::TeachOptions opts;
      opts.name = args.teach;
      opts.dir = args.replay;
      opts.output = args.output;
      return sphered::run_teach_target(cfg, opts);
    }
    if (!args.replay.empty()) {
      sphered::ReplayOptions opts;
      opts.dir = args.replay;
      opts.output = args.output;
      opts.annotate = args.annotate;
      return sphered::run_replay(cfg, opts);
    }
    sphered::DaemonOptions dopts;
    dopts.log_level_from_args = !args.log_level.empty();
    return sphered::run_daemon(cfg, dopts);
  } catch (const sphered::ConfigError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const sphered::StartupError& e) {
    spdlog::error("start-up failed: {}", e.what());
    return 1;
  } catch (const std::exception& e) {
    spdlog::critical("unexpected error: {}", e.what());
    return 1;
  }
}
