#include "app/replay.hpp"

#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include <spdlog/spdlog.h>

#include "sphered/error.hpp"
#include "annotate/annotate.hpp"
#include "io/image_decode.hpp"
#include "io/image_encode.hpp"
#include "io/image_files.hpp"
#include "io/jsonl.hpp"
#include "measure/pipeline.hpp"
#include "registration/registration_config.hpp"

namespace sphered {

int run_replay(const Config& cfg, const ReplayOptions& opts) {
  namespace fs = std::filesystem;
  // A closed output pipe is a write error (EPIPE) with a message, not death by SIGPIPE.
  struct sigaction ign {};
  ign.sa_handler = SIG_IGN;
  sigemptyset(&ign.sa_mask);
  sigaction(SIGPIPE, &ign, nullptr);
  std::error_code ec;
  if (!fs::is_directory(opts.dir, ec)) throw StartupError("--replay: '" + opts.dir + "' is not a readable directory");
  std::string list_error;
  const auto listed = list_image_files(opts.dir, kFrameImageExtensions, &list_error, /*include_special=*/true);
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
  ImageLimits limits;
  limits.exact = cfg.calibration.image_size;
  pipeline.set_collect_edges(!opts.annotate.empty());
  std::size_t ok = 0, empty = 0, errors = 0;
  for (std::size_t i = 0; i < files.size(); ++i) {
    Frame f;
    f.meta.sequence = i;
    f.meta.source_frame_id = i;
    f.meta.name = files[i].filename().string();
    f.meta.t_realtime_ns = now_realtime_ns();
    f.meta.t_monotonic_ns = now_monotonic_ns();
    DecodedImage d = decode_image_file(files[i], limits);
    if (d.ok()) {
      f.image = std::move(d.image);
    } else {
      f.meta.status = FrameStatus::corrupt;
      f.meta.error = d.error;
    }
    Measurement m = pipeline.measure(f);
    registration::to_base_frame(cfg.registration, m);
    // Flushed per line and checked: a full disk or a reader that went away
    // ends the run at the first line that did not get out, named, rc 1.
    errno = 0;
    *out << to_json_line(m) << '\n';
    out->flush();
    if (!*out) {
      const int e = errno;
      const std::string where = opts.output.empty() || opts.output == "-" ? "stdout" : "'" + opts.output + "'";
      if (e == EPIPE)
        spdlog::error("replay: output {} closed by its reader (broken pipe) at line {} ({}): stopping", where, i + 1,
                      f.meta.name);
      else
        spdlog::error("replay: writing line {} ({}) to {} failed ({}): stopping", i + 1, f.meta.name, where,
                      e ? std::strerror(e) : "write error");
      return 1;
    }
    if (!opts.annotate.empty()) {
      // <frame stem>.png: the annotated image sorts and pairs with its source.
      const fs::path png = fs::path(opts.annotate) / (files[i].stem().string() + ".png");
      std::string why;
      if (!write_png_file(png.string(), annotate_frame(f.image, m, &cfg.calibration), 3, &why))
        throw StartupError("--annotate: cannot write '" + png.string() + "': " + why);
    }
    if (m.status == MeasureStatus::ok)
      ++ok;
    else if (m.status == MeasureStatus::no_sphere)
      ++empty;
    else {
      ++errors;
      spdlog::warn("replay: {}: {}", f.meta.name, m.error);
    }
  }
  spdlog::info("replay: {} frames: {} ok, {} without sphere, {} errors", files.size(), ok, empty, errors);
  return 0;
}

}  // namespace sphered
