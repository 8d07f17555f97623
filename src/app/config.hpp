#pragma once
// The whole configuration, validated once at start-up by load_config().
// Keys are documented in docs/configuration.md and sphered.yaml(5); every field's comment
// names its key. Unknown keys, wrong types and out-of-range values throw
// ConfigError naming the key, the value and the rule.
#include <string>

#include "sphered/camera_model.hpp"
#include "capture/camera_config.hpp"
#include "measure/pipeline.hpp"
#include "modbus/modbus_config.hpp"
#include "sphered/error.hpp"

namespace sphered {
class ConfigSection;

struct OutputConfig {
  std::string jsonl;                // output.jsonl: live daemon writes JSON Lines here ("" = off, "-" = stdout)
  int stats_interval_s = 10;        // output.stats_interval_s: periodic counters at info level
  double jsonl_max_mb = 100;        // output.jsonl_max_mb: rotate output.jsonl beyond this size (0 = never)
  int jsonl_keep = 5;               // output.jsonl_keep: rotated files kept (FILE.1 .. FILE.N)
};

struct Config {
  std::string source_path;          // file the config came from (for messages and reload)
  std::string source_text;          // its text as loaded (a reload compares sections against it)
  CameraModel calibration;          // calibration: {...} or calibration_file: path
  PipelineParams pipeline;          // sphere.*, segmentation.*, edges.*, fit.*, geometry.*
  CameraConfig camera;              // camera.*
  ModbusConfig modbus;              // modbus.*
  OutputConfig output;              // output.*
  std::string log_level = "info";   // log_level: trace | debug | info | warn | error
};

Config load_config(const std::string& path);
Config parse_config(const std::string& yaml_text, const std::string& base_dir = ".");

}  // namespace sphered
