#include "app/replay.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <opencv2/imgcodecs.hpp>
#include <spdlog/spdlog.h>

#include "sphered/error.hpp"
#include "annotate/annotate.hpp"
#include "io/image_files.hpp"
#include "io/jsonl.hpp"
#include "measure/pipeline.hpp"

namespace sphered {

int run_replay(const Config& cfg, const ReplayOptions& opts) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(opts.dir, ec)) throw StartupError("--replay: '" + opts.dir + "' is not a readable directory");
  std::string list_error;
  const auto listed = list_image_files(opts.dir, kFrameImageExtensions, &list_error);
  if (!listed) throw StartupError("--replay: " + list_error);
  const std::vector<fs::path>& files = *listed;

  std::ofstream file_out;
  std::ostream* out = &std::cout;
  if (!opts.output.empty() && opts.output != "-") {
    file_out.open(opts.output, std::ios::out | std::ios::trunc);
    if (!file_out) throw StartupError("--output: cannot open '" + opts.output + "' for writing");
    out = &file_out;
  }
  if (files.empty()) spdlog::warn("replay: no image files (png, tif, bmp, pgm, jpg) in '{}'", opts.dir);

  if (!opts.annotate.empty()) {
    fs::create_directories(opts.annotate, ec);
    if (!fs::is_directory(opts.annotate, ec))
      throw StartupError("--annotate: cannot create the directory '" + opts.annotate + "'");
  }

  Pipeline pipeline(cfg.calibration, cfg.pipeline);
  pipeline.set_collect_edges(!opts.annotate.empty());
  std::size_t ok = 0, empty = 0, errors = 0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    Frame f;
    f.meta.sequence = i;
    f.meta.source_frame_id = i;
    f.meta.name = files[i].filename().string();
    f.meta.t_realtime_ns = now_realtime_ns();
    f.meta.t_monotonic_ns = now_monotonic_ns();
    f.image = cv::imread(files[i].string(), cv::IMREAD_GRAYSCALE);
    if (f.image.empty()) {
      f.meta.status = FrameStatus::corrupt;
      f.meta.error = "unreadable or corrupt image file";
    }
    const Measurement m = pipeline.measure(f);
    *out << to_json_line(m) << '\n';
    if (!opts.annotate.empty()) {
      // <frame stem>.png: the annotated image sorts and pairs with its source.
      const fs::path png = fs::path(opts.annotate) / (files[i].stem().string() + ".png");
      if (!cv::imwrite(png.string(), annotate_frame(f.image, m, &cfg.calibration)))
        throw StartupError("--annotate: cannot write '" + png.string() + "'");
    }
    if (m.status == MeasureStatus::ok) ++ok;
    else if (m.status == MeasureStatus::no_sphere) ++empty;
    else {
      ++errors;
      spdlog::warn("replay: {}: {}", f.meta.name, m.error);
    }
  }
  out->flush();
  if (!*out) throw StartupError("--output: write failed");
  spdlog::info("replay: {} frames: {} ok, {} without sphere, {} errors", files.size(), ok, empty, errors);
  return 0;
}

}  // namespace sphered
