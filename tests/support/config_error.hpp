#pragma once
// Shared by the config tests of every area: the ConfigError message a YAML
// text is rejected with (a test failure when it is accepted).
#include <string>

#include <gtest/gtest.h>

#include "app/config.hpp"
#include "sphered/error.hpp"

namespace sphered::test_support {

inline std::string config_error_of(const std::string& yaml) {
  try {
    parse_config(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no ConfigError for:\n" << yaml;
  return {};
}

}  // namespace sphered::test_support
