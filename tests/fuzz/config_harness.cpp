#include "config_harness.hpp"

#include <exception>

#include "app/config.hpp"
#include "sphered/error.hpp"

namespace sphered::fuzz {

std::string run_config(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    // A base directory without files: a calibration_file in the input can
    // only name absolute paths, which read_file() refuses unless regular
    // and small.
    (void)parse_config(text, "/nonexistent-fuzz-dir");
  } catch (const ConfigError& e) {
    // Key and value are cut to ConfigError::kMaxShown; rules are short.
    const std::string what = e.what();
    if (what.size() > 2048) return "ConfigError message of " + std::to_string(what.size()) + " characters";
    if (e.key().size() > ConfigError::kMaxShown + 40 || e.value().size() > ConfigError::kMaxShown + 40)
      return "ConfigError key/value not cut: " + what.substr(0, 300);
  } catch (const std::exception& e) {
    return std::string("unexpected exception (not ConfigError): ") + e.what();
  } catch (...) {
    return "unexpected non-std exception";
  }
  return {};
}

}  // namespace sphered::fuzz
