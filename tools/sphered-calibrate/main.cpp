// sphered-calibrate: command line around sphered::calib. Results go to
// stdout, progress and problems to stderr.
// Exit codes: 0 ok, 2 bad arguments or bad input (no images, mixed sizes,
// too few usable views), 1 unexpected failure.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "calib/calibrate.hpp"
#include "sphered/version.hpp"

namespace {

constexpr const char* kUsage =
    R"(usage: sphered-calibrate --images DIR --board COLSxROWS --square-mm MM --output FILE [options]

Calibrates the camera (Zhang's method: 4 intrinsics fx, fy, cx, cy and the
5 distortion terms k1, k2, p1, p2, k3) from checkerboard images in DIR and
writes FILE in the form sphered's `calibration_file:` reads.

required:
  --images DIR            folder of board images (png, bmp, tif, jpg, pgm), one view each
  --board COLSxROWS       board size in INNER corners, not squares: a board of
                          11 x 8 squares is --board 10x7
  --square-mm MM          square size (pitch) in mm, e.g. 10
  --output FILE           calibration file to write (YAML)

options:
  --reject-outliers       drop views whose error is far above the rest and calibrate again
  --outlier-ratio R       a view is far above the rest when its RMS exceeds R x the median
                          view RMS (and the median + 5 robust sigmas); default 2.5
  --min-views N           fewest usable views accepted (default 10, at least 3)
  --undistort-preview F   also write the first usable image undistorted with the result to F
  -q, --quiet             no progress messages on stderr
  -h, --help              this text
  --version               print the version

exit codes: 0 ok, 2 bad arguments or bad input (no images, mixed image sizes,
too few usable views), 1 unexpected failure.
)";

struct Args {
  std::string images, board, output, preview;
  double square_mm = 0;
  bool reject = false, quiet = false;
  double outlier_ratio = 2.5;
  int min_views = 10;
};

double to_number(const std::string& flag, const std::string& v) {
  std::size_t n = 0;
  double d = 0;
  try {
    d = std::stod(v, &n);
  } catch (const std::exception&) {
    n = 0;
  }
  if (n != v.size() || v.empty()) throw sphered::calib::InputError(flag + " '" + v + "': not a number");
  return d;
}

// Returns false when the program should just exit 0 (help, version).
bool parse_args(int argc, char** argv, Args& a) {
  std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& f = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw sphered::calib::InputError(f + " needs a value (see --help)");
      return args[++i];
    };
    if (f == "-h" || f == "--help") {
      std::cout << kUsage;
      return false;
    }
    if (f == "--version") {
      std::cout << "sphered-calibrate " << sphered::kVersion << "\n";
      return false;
    }
    if (f == "--images")
      a.images = value();
    else if (f == "--board")
      a.board = value();
    else if (f == "--square-mm")
      a.square_mm = to_number(f, value());
    else if (f == "--output")
      a.output = value();
    else if (f == "--undistort-preview")
      a.preview = value();
    else if (f == "--reject-outliers")
      a.reject = true;
    else if (f == "--outlier-ratio") {
      a.outlier_ratio = to_number(f, value());
      if (!(a.outlier_ratio > 1 && a.outlier_ratio <= 100))
        throw sphered::calib::InputError("--outlier-ratio must be in (1, 100]");
    } else if (f == "--min-views") {
      const double n = to_number(f, value());
      if (n != static_cast<int>(n) || n < 3 || n > 10000)
        throw sphered::calib::InputError("--min-views must be an integer in [3, 10000]");
      a.min_views = static_cast<int>(n);
    } else if (f == "-q" || f == "--quiet")
      a.quiet = true;
    else
      throw sphered::calib::InputError("unknown argument '" + f + "' (see --help)");
  }
  std::string missing;
  if (a.images.empty()) missing += " --images";
  if (a.board.empty()) missing += " --board";
  if (a.square_mm == 0) missing += " --square-mm";
  if (a.output.empty()) missing += " --output";
  if (!missing.empty()) throw sphered::calib::InputError("missing required argument(s):" + missing + " (see --help)");
  return true;
}

int run(int argc, char** argv) {
  Args a;
  if (!parse_args(argc, argv, a)) return 0;
  spdlog::set_level(a.quiet ? spdlog::level::warn : spdlog::level::info);
  namespace calib = sphered::calib;
  const calib::BoardSpec board = calib::parse_board(a.board, a.square_mm);
  calib::CalibrationOptions opt;
  opt.reject_outliers = a.reject;
  opt.outlier_ratio = a.outlier_ratio;
  opt.min_views = a.min_views;

  // Fail before the slow part if the result could not be written anyway.
  for (const std::string& out : {a.output, a.preview}) {
    if (out.empty()) continue;
    const std::filesystem::path parent = std::filesystem::path(out).parent_path();
    std::error_code ec;
    if (!parent.empty() && !std::filesystem::is_directory(parent, ec))
      throw calib::InputError("'" + out + "': directory '" + parent.string() + "' does not exist");
  }

  spdlog::info("detecting the {} board in {}", calib::to_string(board), a.images);
  const calib::ViewSet set = calib::load_views(a.images, board, [](const std::string& name, bool found) {
    if (found)
      spdlog::info("  {}: board found", name);
    else
      spdlog::warn("  {}: no board found, skipped", name);
  });
  for (const std::string& u : set.unreadable) spdlog::warn("  {}: not a readable image, skipped", u);
  const calib::CalibrationResult r = calib::calibrate_views(set, board, opt);
  std::cout << calib::summary(r);
  for (const std::string& w : r.coverage.warnings) spdlog::warn("coverage: {}", w);
  calib::write_yaml(a.output, r);
  std::cout << "wrote " << a.output << "\n";
  if (!a.preview.empty()) {
    const cv::Mat img = cv::imread(set.first_image_path, cv::IMREAD_UNCHANGED);
    if (img.empty()) throw std::runtime_error("cannot re-read '" + set.first_image_path + "' for the preview");
    if (!cv::imwrite(a.preview, calib::undistort_preview(img, r.camera)))
      throw std::runtime_error("cannot write the undistorted preview '" + a.preview + "'");
    std::cout << "wrote " << a.preview << " (" << set.first_image_path << " undistorted)\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_mt("sphered-calibrate"));
  spdlog::set_pattern("%^%l%$: %v");
  try {
    return run(argc, argv);
  } catch (const sphered::calib::InputError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::error("unexpected failure: {}", e.what());
    return 1;
  }
}
