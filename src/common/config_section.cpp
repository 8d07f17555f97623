#include "sphered/config_section.hpp"

#include <cmath>
#include <sstream>
#include <unordered_map>
#include <utility>
#include <vector>

namespace sphered {

ConfigSection::ConfigSection(YAML::Node node, std::string path) : node_(std::move(node)), path_(std::move(path)) {
  if (node_ && !node_.IsNull() && !node_.IsMap())
    throw ConfigError(path_.empty() ? "<document>" : path_, render(node_), "must be a mapping of key: value");
}

std::string ConfigSection::key_path(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

bool ConfigSection::has(const std::string& key) const {
  const YAML::Node& cn = node_;
  return cn && cn.IsMap() && cn[key] && !cn[key].IsNull();
}

namespace {

// Counts the nodes under n, stopping at `budget` (aliases make a small file a
// large tree; a cycle never ends).
std::size_t count_nodes(const YAML::Node& n, std::size_t budget, int depth = 0) {
  if (budget == 0 || depth > ConfigSection::kMaxDepth) return budget + 1;
  std::size_t used = 1;
  if (n.IsSequence()) {
    for (const auto& e : n) {
      if (used > budget) break;
      used += count_nodes(e, budget - used, depth + 1);
    }
  } else if (n.IsMap()) {
    for (const auto& kv : n) {
      if (used > budget) break;
      used += count_nodes(kv.first, budget - used, depth + 1);
      if (used > budget) break;
      used += count_nodes(kv.second, budget - used, depth + 1);
    }
  }
  return used;
}

std::string line_of(const YAML::Node& n) {
  const YAML::Mark m = n.Mark();
  return m.line >= 0 ? std::to_string(m.line + 1) : std::string("?");
}

struct DocChecker {
  std::string origin;
  std::size_t nodes = 0;

  [[noreturn]] void fail(const std::string& key, const std::string& value, const std::string& rule) const {
    throw ConfigError(origin + key, value, rule);
  }

  void walk(const YAML::Node& n, const std::string& path, int depth) {
    if (++nodes > ConfigSection::kMaxNodes)
      fail(path.empty() ? "<document>" : path, "<more than " + std::to_string(ConfigSection::kMaxNodes) + " values>",
           "a configuration is far smaller (aliases count once per use)");
    if (depth > ConfigSection::kMaxDepth)
      fail(path, "<nested deeper than " + std::to_string(ConfigSection::kMaxDepth) + " levels>",
           "no sphered key nests that deep");
    if (n.IsSequence()) {
      std::size_t i = 0;
      for (const auto& e : n) walk(e, path + "[" + std::to_string(i++) + "]", depth + 1);
    } else if (n.IsMap()) {
      std::unordered_map<std::string, std::string> seen;  // key -> line
      for (const auto& kv : n) {
        if (!kv.first.IsScalar())
          fail(path.empty() ? "<key at line " + line_of(kv.first) + ">"
                            : path + ".<key at line " + line_of(kv.first) + ">",
               ConfigSection::render(kv.first), "keys must be plain scalars (names), not lists or mappings");
        const std::string k = kv.first.Scalar();
        const std::string kp = path.empty() ? k : path + "." + k;
        const auto [it, fresh] = seen.emplace(k, line_of(kv.first));
        if (!fresh)
          fail(kp, ConfigSection::render(kv.second),
               "given twice in one mapping: line " + it->second + " and line " + line_of(kv.first) + " (remove one)");
        walk(kv.second, kp, depth + 1);
      }
    }
  }
};

}  // namespace

void ConfigSection::check_document(const YAML::Node& doc, const std::string& origin) {
  DocChecker c{origin};
  c.walk(doc, "", 0);
}

std::string ConfigSection::render(const YAML::Node& n) {
  if (!n) return "<missing>";
  if (n.IsScalar()) return "'" + n.Scalar() + "'";  // ConfigError cuts it
  // Big or cyclic structures are described, not printed.
  if (count_nodes(n, 64) > 64)
    return n.IsSequence() ? "<a list of " + std::to_string(n.size()) + " entries>"
                          : "<a mapping of " + std::to_string(n.size()) + " keys>";
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

// Missing keys and explicit nulls both come back as an *undefined* node, so
// `if (!n)` means "not given". (A default YAML::Node() is a defined null.)
YAML::Node ConfigSection::get(const std::string& key) {
  used_.insert(key);
  const YAML::Node& cn = node_;  // const access: never inserts the key
  if (!cn || !cn.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  YAML::Node n = cn[key];
  if (!n || n.IsNull()) return YAML::Node(YAML::NodeType::Undefined);
  return n;
}

void ConfigSection::fail(const std::string& key, const std::string& value, const std::string& rule) const {
  throw ConfigError(key_path(key), value, rule);
}

namespace {
std::string range_rule(double min, double max, const char* what) {
  std::ostringstream o;
  o << "must be " << what;
  if (std::isfinite(min) && std::isfinite(max))
    o << " in [" << min << ", " << max << "]";
  else if (std::isfinite(min))
    o << " >= " << min;
  else if (std::isfinite(max))
    o << " <= " << max;
  return o.str();
}
}  // namespace

double ConfigSection::number(const std::string& key, double def, double min, double max) {
  YAML::Node n = get(key);
  if (!n) return def;
  double v = 0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v))
    fail(key, render(n), range_rule(min, max, "a number"));
  if (v < min || v > max) fail(key, render(n), range_rule(min, max, "a number"));
  return v;
}

std::int64_t ConfigSection::integer(const std::string& key, std::int64_t def, std::int64_t min, std::int64_t max) {
  YAML::Node n = get(key);
  if (!n) return def;
  std::int64_t v = 0;
  const auto rule = [&] {
    std::ostringstream o;
    o << "must be an integer";
    if (min != std::numeric_limits<std::int64_t>::min() && max != std::numeric_limits<std::int64_t>::max())
      o << " in [" << min << ", " << max << "]";
    else if (min != std::numeric_limits<std::int64_t>::min())
      o << " >= " << min;
    else if (max != std::numeric_limits<std::int64_t>::max())
      o << " <= " << max;
    return o.str();
  };
  if (!n.IsScalar() || !YAML::convert<std::int64_t>::decode(n, v)) fail(key, render(n), rule());
  if (v < min || v > max) fail(key, render(n), rule());
  return v;
}

bool ConfigSection::boolean(const std::string& key, bool def) {
  YAML::Node n = get(key);
  if (!n) return def;
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) fail(key, render(n), "must be true or false");
  return v;
}

std::string ConfigSection::string(const std::string& key, const std::string& def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsScalar()) fail(key, render(n), "must be a string");
  return n.Scalar();
}

std::string ConfigSection::choice(const std::string& key, const std::string& def,
                                  std::initializer_list<const char*> allowed) {
  std::string v = string(key, def);
  std::string list;
  for (const char* a : allowed) {
    if (v == a) return v;
    list += (list.empty() ? "" : " | ") + std::string(a);
  }
  fail(key, "'" + v + "'", "must be one of " + list);
}

std::vector<double> ConfigSection::numbers(const std::string& key, std::size_t min_size, std::size_t max_size) {
  YAML::Node n = get(key);
  std::ostringstream rule;
  rule << "must be a list of " << min_size;
  if (max_size != min_size) rule << " to " << max_size;
  rule << " numbers";
  if (!n) {
    if (min_size == 0) return {};
    fail(key, "<missing>", rule.str() + " (required)");
  }
  if (!n.IsSequence() || n.size() < min_size || n.size() > max_size) fail(key, render(n), rule.str());
  std::vector<double> out;
  for (const auto& e : n) {
    double v = 0;
    if (!e.IsScalar() || !YAML::convert<double>::decode(e, v) || !std::isfinite(v)) fail(key, render(n), rule.str());
    out.push_back(v);
  }
  return out;
}

std::vector<std::string> ConfigSection::strings(const std::string& key, const std::vector<std::string>& def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (n.IsScalar()) return {n.Scalar()};
  if (!n.IsSequence()) fail(key, render(n), "must be a string or a list of strings");
  if (n.size() > 1024) fail(key, render(n), "at most 1024 entries");
  std::vector<std::string> out;
  for (const auto& e : n) {
    if (!e.IsScalar()) fail(key, render(n), "must be a string or a list of strings");
    out.push_back(e.Scalar());
  }
  return out;
}

ConfigSection ConfigSection::section(const std::string& key) {
  YAML::Node n = get(key);
  if (n && !n.IsMap()) fail(key, render(n), "must be a mapping of key: value");
  return ConfigSection(n, key_path(key));
}

std::vector<ConfigSection> ConfigSection::sections(const std::string& key, std::size_t max_size) {
  YAML::Node n = get(key);
  std::vector<ConfigSection> out;
  if (!n) return out;
  if (!n.IsSequence()) fail(key, render(n), "must be a list of mappings");
  if (n.size() > max_size)
    fail(key, "<a list of " + std::to_string(n.size()) + " entries>",
         "at most " + std::to_string(max_size) + " entries");
  for (std::size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsMap()) fail(key + "[" + std::to_string(i) + "]", render(n[i]), "must be a mapping of key: value");
    out.emplace_back(n[i], key_path(key) + "[" + std::to_string(i) + "]");
  }
  return out;
}

YAML::Node ConfigSection::raw(const std::string& key) { return get(key); }

void ConfigSection::finish() const {
  if (node_ && node_.IsMap()) {
    for (const auto& kv : node_) {
      // check_document() refuses such keys first; a section built on an
      // unchecked node must still not throw anything but ConfigError.
      if (!kv.first.IsScalar())
        throw ConfigError(key_path("<key at line " + line_of(kv.first) + ">"), render(kv.first),
                          "keys must be plain scalars (names), not lists or mappings");
      const std::string k = kv.first.Scalar();
      if (!used_.count(k)) throw ConfigError(key_path(k), render(kv.second), "unknown key");
    }
  }
}

}  // namespace sphered
