#pragma once
// `sphered --teach-target NAME --replay DIR [--output FILE]`: a target's
// geometry from measured frames. Every frame of DIR is measured with the
// configured pipeline (targets ignored); the frames whose valid spheres are
// the same ones as in the first usable frame (same ids, >= 3) are aligned
// rigidly onto that frame and averaged, and the result is written as a
// `targets:` entry in target coordinates (origin at sphere 0, x toward sphere
// 1, z normal to spheres 0-1-2) with the per-sphere scatter as comments.
// The target may stay still or be moved between frames (averaging over poses
// also averages out pose-dependent errors). Main thread; start-up style
// errors (StartupError) for what makes teaching impossible.
#include <string>

#include "app/config.hpp"

namespace sphered {

struct TeachOptions {
  std::string name;    // --teach-target NAME
  std::string dir;     // --replay DIR
  std::string output;  // --output FILE ("" or "-" = stdout)
};

int run_teach_target(const Config& cfg, const TeachOptions& opts);

}  // namespace sphered
