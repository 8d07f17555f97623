#pragma once
// accuracy-report's envelope section (issue #11): one table row per
// condition of sphered::eval::envelope_conditions() with the Cramer-Rao bound,
// sphered's mean / max 3D error, the share within 3 sigma and the two peers
// (the plain OpenCV pipeline and the gradient-maximum prototype), and a CSV of
// every sphere for tools/accuracy-report/plot_envelope.py.
#include <string>

namespace sphered::tools {

// Prints the markdown table to stdout; writes the CSV when csv_path is not
// empty. frames_scale < 1 renders fewer frames per condition (--quick).
// Returns false if the CSV cannot be written.
// `only`: when not empty, the conditions whose name contains it (e.g. "cluttered").
bool envelope_report(const std::string& csv_path, double frames_scale, const std::string& only = {});

}  // namespace sphered::tools
