#include "app/config.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>
#include <yaml-cpp/yaml.h>

#include "io/image_decode.hpp"
#include "sphered/calibration_config.hpp"
#include "sphered/config_section.hpp"
#include "targets/target_spec.hpp"

namespace sphered {

namespace {

// Config and calibration files: a regular file of at most kMaxFileBytes,
// checked with stat() before it is opened, so a FIFO cannot hang start-up and
// /dev/zero cannot fill the memory.
std::string read_file(const std::filesystem::path& p, const std::string& key) {
  const std::string shown = "'" + p.string() + "'";
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0)
    throw ConfigError(key, shown, std::string("file must exist and be readable (") + std::strerror(errno) + ")");
  if (!S_ISREG(st.st_mode))
    throw ConfigError(key, shown,
                      std::string("not a regular file (") +
                          (S_ISDIR(st.st_mode)                          ? "a directory"
                           : S_ISFIFO(st.st_mode)                       ? "a FIFO"
                           : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                                                                        : "a special file") +
                          ")");
  constexpr std::size_t kMax = ConfigSection::kMaxFileBytes;
  if (static_cast<std::uintmax_t>(st.st_size) > kMax)
    throw ConfigError(
        key, shown,
        "file is " + std::to_string(st.st_size) + " bytes, at most " + std::to_string(kMax) + " (64 KiB) are read");
  // O_NONBLOCK: if the path was swapped for a FIFO since stat(), open() must
  // not wait for a writer; fstat() then refuses it.
  const int fd = ::open(p.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0)
    throw ConfigError(key, shown, std::string("file must exist and be readable (") + std::strerror(errno) + ")");
  struct stat fst {};
  if (::fstat(fd, &fst) != 0 || !S_ISREG(fst.st_mode)) {
    ::close(fd);
    throw ConfigError(key, shown, "not a regular file");
  }
  std::string text;
  char buf[65536];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int e = errno;
      ::close(fd);
      throw ConfigError(key, shown, std::string("cannot be read (") + std::strerror(e) + ")");
    }
    if (n == 0) break;
    text.append(buf, static_cast<std::size_t>(n));
    if (text.size() > kMax) {  // it grew since stat()
      ::close(fd);
      throw ConfigError(key, shown, "file is larger than " + std::to_string(kMax) + " bytes (64 KiB)");
    }
  }
  ::close(fd);
  return text;
}

// Counts the documents of a YAML text and remembers where each starts, without
// building nodes. yaml-cpp 0.7's LoadAll() never returns on a text whose
// top level begins with a stray ',' (the parser reports a new empty document
// at the same place for ever, and memory grows): the fuzzer found it. Walking
// the documents ourselves lets a document that does not advance the input be
// a syntax error instead of a hung start-up.
class DocumentMarks final : public YAML::EventHandler {
 public:
  struct Doc {
    YAML::Mark start;
    std::optional<YAML::Mark> first_node;
  };
  std::vector<Doc> docs;

  void OnDocumentStart(const YAML::Mark& m) override { docs.push_back({m, std::nullopt}); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& m, YAML::anchor_t) override { note(m); }
  void OnAlias(const YAML::Mark& m, YAML::anchor_t) override { note(m); }
  void OnScalar(const YAML::Mark& m, const std::string&, YAML::anchor_t, const std::string&) override { note(m); }
  void OnSequenceStart(const YAML::Mark& m, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {
    note(m);
  }
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark& m, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {
    note(m);
  }
  void OnMapEnd() override {}

 private:
  void note(const YAML::Mark& m) {
    if (!docs.empty() && !docs.back().first_node) docs.back().first_node = m;
  }
};

std::string at_line_column(const YAML::Mark& m) {
  return "line " + std::to_string(m.line + 1) + ", column " + std::to_string(m.column + 1);
}

// One YAML document, checked by ConfigSection::check_document(). `key_prefix`
// is "" for the main config and names the file for a calibration file.
YAML::Node parse_yaml(const std::string& text, const std::string& origin, const std::string& key_prefix) {
  if (text.size() > ConfigSection::kMaxFileBytes)
    throw ConfigError(origin + ": " + std::to_string(text.size()) + " bytes, at most " +
                      std::to_string(ConfigSection::kMaxFileBytes) + " (64 KiB) are read");
  YAML::Node doc;
  try {
    // First the document structure (at most two documents are looked at: one
    // is read, a second is an error), then the one document itself.
    std::istringstream in(text);
    YAML::Parser parser(in);
    DocumentMarks marks;
    while (marks.docs.size() < 2 && parser.HandleNextDocument(marks)) {
      const auto& d = marks.docs;
      if (d.size() == 2 && d[1].start.pos == d[0].start.pos) {
        const auto pos = static_cast<std::size_t>(d[1].start.pos);
        const std::string what = pos < text.size() ? std::string("'") + text[pos] + "'" : "the end of the file";
        throw ConfigError(origin + ": YAML syntax error at " + at_line_column(d[1].start) + ": unexpected " + what +
                          " where a document should start (a stray ',' or ']' at the top level?)");
      }
    }
    if (marks.docs.size() > 1)
      throw ConfigError(origin + ": a second YAML document starts at line " +
                        std::to_string(marks.docs[1].first_node.value_or(marks.docs[1].start).line + 1) +
                        " ('---'): sphered reads exactly one document per file; merge them or remove the separator");
    if (!marks.docs.empty()) doc = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(origin + ": YAML syntax error at " + at_line_column(e.mark) + ": " + ConfigError::clip(e.msg));
  }
  ConfigSection::check_document(doc, key_prefix);
  return doc;
}

// segmentation.search_roi: [x, y, w, h], a list of them, or the path of a mask
// image (non-zero = search), relative to the config file.
void parse_search_roi(ConfigSection& s, const std::filesystem::path& base_dir, const CameraModel& cal,
                      SegmentParams& seg) {
  if (!s.has("search_roi")) return;
  const YAML::Node n = s.raw("search_roi");
  const std::string key = s.key_path("search_roi");
  const char* rule =
      "must be [x, y, width, height], a list of such rectangles (integers, width and height >= 8, x, y >= 0), or "
      "the path of a mask image";
  if (n.IsScalar()) {
    std::filesystem::path mp = n.as<std::string>();
    if (mp.is_relative()) mp = base_dir / mp;
    // The daemon's own decoder (PNG, PGM/PPM; size checked from the header; a
    // FIFO or device refused without blocking): no imgcodecs in the daemon.
    ImageLimits limits;
    limits.exact = cal.image_size;
    DecodedImage d = decode_image_file(mp, limits);
    if (!d.ok())
      throw ConfigError(key, "'" + mp.string() + "'",
                        "mask image must exist and be readable (PNG or PGM/PPM): " + d.error);
    cv::Mat mask = std::move(d.image);
    if (cal.image_size && mask.size() != *cal.image_size)
      throw ConfigError(key, "'" + mp.string() + "'", "mask image must have calibration.image_size");
    if (cv::countNonZero(mask) == 0) throw ConfigError(key, "'" + mp.string() + "'", "mask image must not be all 0");
    seg.search_mask = mask;
    return;
  }
  if (!n.IsSequence() || n.size() == 0) throw ConfigError(key, ConfigSection::render(n), rule);
  const auto rect_of = [&](const YAML::Node& r) {
    if (!r.IsSequence() || r.size() != 4) throw ConfigError(key, ConfigSection::render(n), rule);
    int v[4];
    for (std::size_t i = 0; i < 4; ++i) {
      double d = 0;
      if (!r[i].IsScalar() || !YAML::convert<double>::decode(r[i], d) || d != std::floor(d) || d < 0 || d > 65535)
        throw ConfigError(key, ConfigSection::render(n), rule);
      v[i] = static_cast<int>(d);
    }
    if (v[2] < 8 || v[3] < 8) throw ConfigError(key, ConfigSection::render(n), rule);
    if (cal.image_size && (v[0] + v[2] > cal.image_size->width || v[1] + v[3] > cal.image_size->height))
      throw ConfigError(key, ConfigSection::render(n), "rectangles must lie inside calibration.image_size");
    seg.search_rects.emplace_back(v[0], v[1], v[2], v[3]);
  };
  if (n[0].IsScalar())
    rect_of(n);
  else
    for (const YAML::Node& r : n) rect_of(r);
}

void parse_pipeline(ConfigSection& root, PipelineParams& p, const std::filesystem::path& base_dir,
                    const CameraModel& cal) {
  {
    ConfigSection s = root.section("sphere");
    if (!s.has("radius_mm")) s.fail("radius_mm", "<missing>", "required: the reference sphere's radius in mm, > 0");
    p.radius_mm = s.number("radius_mm", 14.0, 0.1, 1000.0);
    p.expected_spheres = static_cast<int>(s.integer("expected_count", 0, 0, 64));
    p.max_shape_error_px = s.number("max_shape_error_px", p.max_shape_error_px, 0.001, 100.0);
    if (s.has("expected_range_mm")) {
      const auto z = s.numbers("expected_range_mm", 2, 2);
      if (!(z[0] > p.radius_mm) || !(z[1] > z[0]) || z[1] > 1e6)
        s.fail("expected_range_mm", ConfigSection::render(s.raw("expected_range_mm")),
               "must be [zmin, zmax] in mm with sphere.radius_mm < zmin < zmax <= 1e6");
      p.expected_zmin_mm = z[0];
      p.expected_zmax_mm = z[1];
    }
    p.max_sigma_mm = s.number("max_sigma_mm", p.max_sigma_mm, 1e-6, 1000.0);
    p.min_free_rim = s.number("min_free_rim", p.min_free_rim, 0.5, 1.0);
    s.finish();
  }
  {
    ConfigSection s = root.section("segmentation");
    p.segment.polarity = s.choice("polarity", p.segment.polarity, kPolarityNames);
    p.segment.decimation = static_cast<int>(s.integer("decimation", p.segment.decimation, 1, 16));
    p.segment.threshold = s.number("threshold", p.segment.threshold, -1, 255);
    p.segment.level_fraction = s.number("level_fraction", p.segment.level_fraction, 0.05, 0.95);
    p.segment.min_radius_px = s.number("min_radius_px", p.segment.min_radius_px, 3, 5000);
    p.segment.max_radius_px = s.number("max_radius_px", p.segment.max_radius_px, 3, 5000);
    if (p.segment.max_radius_px < p.segment.min_radius_px)
      s.fail("max_radius_px", std::to_string(p.segment.max_radius_px), "must be >= segmentation.min_radius_px");
    p.segment.min_fill = s.number("min_fill", p.segment.min_fill, 0.05, 1.0);
    p.segment.max_blobs = static_cast<int>(s.integer("max_blobs", p.segment.max_blobs, 1, 64));
    p.segment.border_margin_px = static_cast<int>(s.integer("border_margin_px", p.segment.border_margin_px, 0, 100));
    p.tracking = s.boolean("tracking", p.tracking);
    p.redetect_every = static_cast<int>(s.integer("redetect_every", p.redetect_every, 0, 1000000));
    const std::string es = s.choice("edge_search", "auto", {"auto", "off", "always"});
    p.segment.edge_search = es == "off" ? EdgeSearch::off : es == "always" ? EdgeSearch::always : EdgeSearch::automatic;
    p.segment.min_rim_fraction = s.number("min_rim_fraction", p.segment.min_rim_fraction, 0.1, 1.0);
    parse_search_roi(s, base_dir, cal, p.segment);
    s.finish();
  }
  {
    ConfigSection s = root.section("edges");
    p.edges.op = s.choice("operator", p.edges.op, zernike::kOperatorNames);
    p.edges.window = static_cast<int>(s.integer("window", p.edges.window, 5, 15));
    if (p.edges.window % 2 == 0) s.fail("window", std::to_string(p.edges.window), "must be odd");
    p.edges.min_contrast = s.number("min_contrast", p.edges.min_contrast, 0.5, 255);
    p.edges.max_spread_px = s.number("max_spread_px", p.edges.max_spread_px, 0.001, 5);
    p.edges.max_offset_px = s.number("max_offset_px", p.edges.max_offset_px, 0.1, 3);
    p.edges.ramp_correction = s.boolean("ramp_correction", p.edges.ramp_correction);
    p.edges.edge_width_px = s.number("edge_width_px", p.edges.edge_width_px, -1, 10);
    p.edges.curvature_correction = s.boolean("curvature_correction", p.edges.curvature_correction);
    p.band_half_width_px = static_cast<int>(s.integer("band_half_width_px", p.band_half_width_px, 1, 10));
    p.max_candidates = static_cast<int>(s.integer("max_candidates", p.max_candidates, 0, 1000000));
    p.impulse_filter = s.boolean("impulse_filter", p.impulse_filter);
    p.profile_refine = s.boolean("profile_refine", p.profile_refine);
    p.profile_reach_px = s.number("profile_reach_px", p.profile_reach_px, 0, 40);
    if (p.profile_reach_px > 0 && p.profile_reach_px < 4)
      s.fail("profile_reach_px", ConfigSection::render(s.raw("profile_reach_px")),
             "must be 0 (automatic) or in [4, 40]: within 4 px the limb ramp cannot be told from the blur");
    p.impulse_threshold = s.number("impulse_threshold", p.impulse_threshold, 1, 255);
    s.finish();
  }
  {
    ConfigSection s = root.section("fit");
    p.fit.min_points = static_cast<int>(s.integer("min_points", p.fit.min_points, 6, 100000));
    p.fit.outlier_sigma = s.number("outlier_sigma", p.fit.outlier_sigma, 1.0, 100);
    p.fit.outlier_floor_px = s.number("outlier_floor_px", p.fit.outlier_floor_px, 0.0, 10);
    p.fit.max_rounds = static_cast<int>(s.integer("max_rounds", p.fit.max_rounds, 0, 50));
    p.fit.geometric_refine = s.boolean("geometric_refine", p.fit.geometric_refine);
    p.max_fit_rms_px = s.number("max_rms_px", p.max_fit_rms_px, 0.001, 100);
    s.finish();
  }
  {
    ConfigSection s = root.section("geometry");
    p.center_method = s.choice("center_method", p.center_method, kCenterMethodNames);
    s.finish();
  }
}

Config parse_root(const YAML::Node& doc, const std::filesystem::path& base_dir, const std::string& origin) {
  Config cfg;
  cfg.source_path = origin;
  ConfigSection root(doc, "");
  const bool inline_cal = root.has("calibration");
  const bool file_cal = root.has("calibration_file");
  if (inline_cal == file_cal)
    throw ConfigError("calibration", inline_cal ? "<both given>" : "<missing>",
                      "exactly one of 'calibration' (inline) or 'calibration_file' (path) is required");
  if (inline_cal) {
    ConfigSection s = root.section("calibration");
    cfg.calibration = parse_calibration(s);
    s.finish();
  } else {
    std::filesystem::path p = root.string("calibration_file", "");
    if (p.is_relative()) p = base_dir / p;
    // The shipped config/sphered.yaml points here before any calibration
    // exists: say how to make one rather than only that the file is missing.
    std::error_code ec;
    if (!std::filesystem::exists(p, ec))
      throw ConfigError("calibration_file", "'" + p.string() + "'",
                        "file does not exist: calibrate this camera first with  sphered-calibrate --images DIR "
                        "--board COLSxROWS --square-mm MM --output " +
                            p.string() + "  (see sphered-calibrate(1))");
    const YAML::Node cal =
        parse_yaml(read_file(p, "calibration_file"), p.string(), "calibration_file " + p.string() + ": ");
    // A sphered-calibrate file has the keys under `calibration:` (plus metadata);
    // a bare file has them at the top level.
    ConfigSection file_root(cal, "");
    if (file_root.has("calibration")) {
      ConfigSection s = file_root.section("calibration");
      cfg.calibration = parse_calibration(s);
      s.finish();
    } else {
      ConfigSection s(cal, "");
      cfg.calibration = parse_calibration(s);
      // Bare files may carry extra metadata keys; only the three above are read.
    }
  }
  parse_pipeline(root, cfg.pipeline, base_dir, cfg.calibration);
  cfg.pipeline.targets = parse_targets(root);  // targets: (targets/target_spec.hpp)
  {
    ConfigSection s = root.section("camera");
    cfg.camera = parse_camera_config(s, cfg.calibration);
  }
  {
    ConfigSection s = root.section("modbus");
    cfg.modbus = parse_modbus_config(s);
    if (cfg.modbus.result_max_age_ms < 0) cfg.modbus.result_max_age_ms = cfg.camera.frame_timeout_ms;
  }
  {
    ConfigSection s = root.section("output");
    cfg.output.jsonl = s.string("jsonl", cfg.output.jsonl);
    cfg.output.stats_interval_s =
        static_cast<int>(s.integer("stats_interval_s", cfg.output.stats_interval_s, 0, 86400));
    cfg.output.registration_capture = s.string("registration_capture", cfg.output.registration_capture);
    cfg.output.jsonl_max_mb = s.number("jsonl_max_mb", cfg.output.jsonl_max_mb, 0, 1e6);
    if (cfg.output.jsonl_max_mb > 0 && cfg.output.jsonl_max_mb < 0.01)
      s.fail("jsonl_max_mb", ConfigSection::render(s.raw("jsonl_max_mb")), "must be 0 (never rotate) or >= 0.01");
    cfg.output.jsonl_keep = static_cast<int>(s.integer("jsonl_keep", cfg.output.jsonl_keep, 0, 1000));
    {
      ConfigSection f = s.section("save_frames");
      SaveFramesConfig& sf = cfg.output.save_frames;
      sf.enabled = f.boolean("enabled", sf.enabled);
      sf.dir = f.string("dir", sf.dir);
      if (sf.enabled && sf.dir.empty()) f.fail("dir", "''", "must name a folder when save_frames.enabled is true");
      sf.ring = static_cast<int>(f.integer("ring", sf.ring, 1, 200));
      sf.max_sets = static_cast<int>(f.integer("max_sets", sf.max_sets, 1, 10000));
      sf.min_interval_s = f.number("min_interval_s", sf.min_interval_s, 0, 86400);
      sf.on_error = f.boolean("on_error", sf.on_error);
      sf.on_invalid = f.boolean("on_invalid", sf.on_invalid);
      f.finish();
    }
    s.finish();
  }
  {
    ConfigSection s = root.section("http");
    cfg.http = parse_http_config(s);
  }
  {
    ConfigSection s = root.section("registration");
    cfg.registration = registration::parse_registration_config(s);
  }
  if (!cfg.output.registration_capture.empty() && !cfg.modbus.enabled)
    throw ConfigError("output.registration_capture", "'" + cfg.output.registration_capture + "'",
                      "needs modbus.enabled: true (the robot writes its pose and triggers over Modbus)");
  cfg.log_level = root.choice("log_level", cfg.log_level, {"trace", "debug", "info", "warn", "error"});
  root.finish();
  return cfg;
}

}  // namespace

Config parse_config(const std::string& yaml_text, const std::string& base_dir) {
  return parse_root(parse_yaml(yaml_text, "<config>", ""), base_dir, "<config>");
}

Config load_config(const std::string& path) {
  const std::filesystem::path p(path);
  const std::string text = read_file(p, "--config");
  Config cfg = parse_root(parse_yaml(text, path, ""), p.has_parent_path() ? p.parent_path() : ".", path);
  cfg.source_text = text;
  return cfg;
}

}  // namespace sphered
