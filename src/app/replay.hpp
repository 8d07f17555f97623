#pragma once
// `sphered --replay DIR`: the same Pipeline over saved frames, JSON Lines out.
#include <string>

#include "app/config.hpp"

namespace sphered {

struct ReplayOptions {
  std::string dir;       // --replay DIR
  std::string output;    // --output FILE ("" or "-" = stdout)
  std::string annotate;  // --annotate OUTDIR: one annotated PNG per frame ("" = off)
};

// Returns the process exit code (0 = run completed, 1 = a line could not be
// written: full disk, closed pipe; the log names the line). Throws StartupError when
// DIR or the output cannot be opened.
int run_replay(const Config& cfg, const ReplayOptions& opts);

}  // namespace sphered
