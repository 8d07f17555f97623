#pragma once
// The whole configuration, validated once at start-up by load_config().
// Keys are documented in docs/configuration.md and sphered.yaml(5); every field's comment
// names its key. Unknown keys, wrong types and out-of-range values throw
// ConfigError naming the key, the value and the rule.
#include <string>

#include "sphered/camera_model.hpp"
#include "capture/camera_config.hpp"
#include "measure/pipeline.hpp"
#include "http/http_config.hpp"
#include "modbus/modbus_config.hpp"
#include "registration/registration_config.hpp"
#include "sphered/error.hpp"

namespace sphered {
class ConfigSection;

// output.save_frames: the last `ring` raw frames are kept in memory and written
// (lossless PNG + their JSON lines, a folder that `sphered --replay` reads) on
// request (SIGUSR1) and automatically when a frame's status is an error or a
// sphere goes invalid, at most once per min_interval_s, into `dir`, keeping at
// most max_sets folders (the oldest is deleted first).
struct SaveFramesConfig {
  bool enabled = false;                               // output.save_frames.enabled
  std::string dir = "/var/lib/sphered/saved-frames";  // output.save_frames.dir
  int ring = 10;                                      // output.save_frames.ring: frames kept in memory (1..200)
  int max_sets = 20;                                  // output.save_frames.max_sets: folders kept in dir (1..10000)
  double min_interval_s = 60;  // output.save_frames.min_interval_s: between automatic saves (0..86400)
  bool on_error = true;        // output.save_frames.on_error: save when a frame's status is error
  bool on_invalid = true;      // output.save_frames.on_invalid: save when a sphere goes invalid
};

struct OutputConfig {
  std::string jsonl;          // output.jsonl: live daemon writes JSON Lines here ("" = off, "-" = stdout)
  int stats_interval_s = 10;  // output.stats_interval_s: periodic counters at info level
  std::string
      registration_capture;      // output.registration_capture: folder for live robot pose + result pairs ("" = off)
  double jsonl_max_mb = 100;     // output.jsonl_max_mb: rotate output.jsonl beyond this size (0 = never)
  int jsonl_keep = 5;            // output.jsonl_keep: rotated files kept (FILE.1 .. FILE.N)
  SaveFramesConfig save_frames;  // output.save_frames.*
};

struct Config {
  std::string source_path;                        // file the config came from (for messages and reload)
  std::string source_text;                        // its text as loaded (a reload compares sections against it)
  CameraModel calibration;                        // calibration: {...} or calibration_file: path
  PipelineParams pipeline;                        // sphere.*, segmentation.*, edges.*, fit.*, geometry.*
  CameraConfig camera;                            // camera.*
  ModbusConfig modbus;                            // modbus.*
  HttpConfig http;                                // http.*
  OutputConfig output;                            // output.*
  registration::RegistrationConfig registration;  // registration.*: camera -> robot base (sphered-register)
  std::string log_level = "info";                 // log_level: trace | debug | info | warn | error
};

Config load_config(const std::string& path);
Config parse_config(const std::string& yaml_text, const std::string& base_dir = ".");

}  // namespace sphered
