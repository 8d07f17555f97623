#pragma once
// Strict YAML reading: every accessor names the full key path in its error,
// marks the key as read, and finish() rejects every key nobody read. Used only
// at start-up (throws ConfigError, per the error policy in error.hpp).
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "sphered/enum_names.hpp"
#include "sphered/error.hpp"

namespace sphered {

class ConfigSection {
 public:
  // path: dotted prefix of this section ("" for the document root).
  ConfigSection(YAML::Node node, std::string path);

  const std::string& path() const { return path_; }
  std::string key_path(const std::string& key) const;
  bool has(const std::string& key) const;
  bool empty() const { return !node_ || node_.IsNull() || node_.size() == 0; }

  double number(const std::string& key, double def, double min = -std::numeric_limits<double>::infinity(),
                double max = std::numeric_limits<double>::infinity());
  std::int64_t integer(const std::string& key, std::int64_t def,
                       std::int64_t min = std::numeric_limits<std::int64_t>::min(),
                       std::int64_t max = std::numeric_limits<std::int64_t>::max());
  bool boolean(const std::string& key, bool def);
  std::string string(const std::string& key, const std::string& def);
  // One of `allowed`; the error lists them.
  std::string choice(const std::string& key, const std::string& def, std::initializer_list<const char*> allowed);
  // One of an enumeration's names (its EnumTable, sphered/enum_names.hpp); the error lists them.
  template <class E, std::size_t N>
  E choice(const std::string& key, E def, const EnumTable<E, N>& table) {
    const std::string v = string(key, enum_name(table, def));
    if (const auto e = enum_value(table, v)) return *e;
    fail(key, "'" + v + "'", "must be one of " + enum_names(table));
  }
  // A list of numbers; size must be in [min_size, max_size].
  std::vector<double> numbers(const std::string& key, std::size_t min_size, std::size_t max_size);
  std::vector<std::string> strings(const std::string& key, const std::vector<std::string>& def);
  // A nested mapping (missing -> empty section; wrong type -> error).
  ConfigSection section(const std::string& key);
  // A sequence of at most max_size mappings, each as its own section
  // ("key[3].field"); the size is checked before any entry is read.
  std::vector<ConfigSection> sections(const std::string& key, std::size_t max_size = 1024);
  // Raw access for unusual shapes; marks the key consumed.
  YAML::Node raw(const std::string& key);
  // Throws ConfigError naming the first key nobody read. Every parser calls
  // finish() on each section it reads, once it has read all its keys.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& value, const std::string& rule) const;
  // Value as text for messages, bounded: long scalars are cut, large lists
  // and mappings summarised.
  static std::string render(const YAML::Node& n);

  // Limits every YAML document sphered reads (config, calibration_file) is
  // held to before any key is read.
  // 64 KiB: a config is a few KB, a sphered-calibrate file ~100 bytes a view
  // (600 views fit). yaml-cpp needs ~0.5 s for 256 KiB of the densest YAML
  // (flow lists of empty mappings) on an idle core; at 64 KiB a bad file is
  // refused well within a second even on a loaded machine.
  static constexpr std::size_t kMaxFileBytes = 64 << 10;
  static constexpr std::size_t kMaxNodes = 100000;  // values, aliases counted where they are used
  static constexpr int kMaxDepth = 32;
  // Throws ConfigError (keys prefixed with `origin`, "" for the main config) on what the key readers could
  // not tell apart: a key that is not a plain scalar, a key given twice in one
  // mapping (naming both lines), nesting deeper than kMaxDepth, more than
  // kMaxNodes values (alias bombs).
  static void check_document(const YAML::Node& doc, const std::string& origin);

 private:
  YAML::Node get(const std::string& key);
  YAML::Node node_;
  std::string path_;
  std::set<std::string> used_;
};

}  // namespace sphered
