#include "calib/calibrate.hpp"

#include <algorithm>
#include <cctype>
#include <limits>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <yaml-cpp/yaml.h>

#include "io/image_files.hpp"
#include "sphered/version.hpp"

namespace sphered::calib {

namespace fs = std::filesystem;

BoardSpec parse_board(const std::string& text, double square_mm) {
  BoardSpec b;
  const auto x = text.find_first_of("xX");
  const std::string rule =
      "--board must be COLSxROWS, the number of INNER corners (e.g. 10x7 for a board of 11 x 8 "
      "squares), each at least 2";
  if (x == std::string::npos) throw InputError("--board '" + text + "': " + rule);
  try {
    std::size_t n1 = 0, n2 = 0;
    const std::string a = text.substr(0, x), c = text.substr(x + 1);
    b.cols = std::stoi(a, &n1);
    b.rows = std::stoi(c, &n2);
    if (n1 != a.size() || n2 != c.size()) throw std::invalid_argument("trailing characters");
  } catch (const std::exception&) {
    throw InputError("--board '" + text + "': " + rule);
  }
  if (b.cols < 2 || b.rows < 2 || b.cols > 200 || b.rows > 200) throw InputError("--board '" + text + "': " + rule);
  if (!(square_mm > 0) || !std::isfinite(square_mm) || square_mm > 1000)
    throw InputError(fmt::format("--square-mm {}: must be a positive square size in mm (at most 1000)", square_mm));
  b.square_mm = square_mm;
  return b;
}

std::string to_string(const BoardSpec& b) { return std::to_string(b.cols) + "x" + std::to_string(b.rows); }

std::vector<cv::Point2f> detect_corners(const cv::Mat& gray, const BoardSpec& board) {
  CV_Assert(gray.type() == CV_8UC1 && !gray.empty());
  const cv::Size pattern(board.cols, board.rows);
  const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  // pyrDown's output pixel i is centred on input pixel 2i, so coordinates
  // scale by exactly 2 per level.
  cv::Mat small = gray;
  int scale = 1;
  while (std::max(small.cols, small.rows) > 1400) {
    cv::pyrDown(small, small);
    scale *= 2;
  }
  std::vector<cv::Point2f> corners;
  bool found = cv::findChessboardCorners(small, pattern, corners, flags);
  if (found) {
    for (auto& p : corners) p *= static_cast<float>(scale);
  } else if (scale > 1) {
    // Small or far boards may only be found at full resolution.
    found = cv::findChessboardCorners(gray, pattern, corners, flags);
  }
  if (!found || corners.size() != static_cast<std::size_t>(board.cols * board.rows)) return {};

  // Window: about a third of the smallest corner spacing, so no neighbouring
  // corner falls inside it, yet wide enough to average the noise.
  double spacing = 1e30;
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) {
      const cv::Point2f p = corners[static_cast<std::size_t>(r * board.cols + c)];
      if (c + 1 < board.cols)
        spacing = std::min(spacing, double(cv::norm(p - corners[static_cast<std::size_t>(r * board.cols + c + 1)])));
      if (r + 1 < board.rows)
        spacing = std::min(spacing, double(cv::norm(p - corners[static_cast<std::size_t>((r + 1) * board.cols + c)])));
    }
  }
  const int win = std::clamp(static_cast<int>(std::lround(spacing * 0.3)), 3, 20);
  cv::cornerSubPix(gray, corners, cv::Size(win, win), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 100, 1e-4));
  for (const auto& p : corners)
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return {};
  return corners;
}

namespace {

// Calibration views may be colour (.ppm too): they are read as grey.
constexpr std::string_view kViewExtensions[] = {".png",  ".bmp", ".tif", ".tiff", ".jpg",
                                                ".jpeg", ".pgm", ".pnm", ".ppm"};

std::string size_text(cv::Size s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

std::string join(const std::vector<std::string>& v, std::size_t max_items = 1000) {
  std::string out;
  for (std::size_t i = 0; i < v.size() && i < max_items; ++i) out += (i ? ", " : "") + v[i];
  if (v.size() > max_items) out += fmt::format(" and {} more", v.size() - max_items);
  return out;
}

// Numbers go out as text so that the calibration keeps the shortest string
// that reads back as the same double, and metadata stays short and readable.
std::string exact(double v) { return fmt::format("{}", v); }
std::string short6(double v) { return fmt::format("{:.6g}", v); }
std::vector<std::string> exact(const std::vector<double>& v) {
  std::vector<std::string> out;
  for (double x : v) out.push_back(exact(x));
  return out;
}

std::string utc_now_iso8601() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

double outlier_threshold(const std::vector<double>& e, const CalibrationOptions& opt) {
  const double m = median(e);
  std::vector<double> dev(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) dev[i] = std::abs(e[i] - m);
  const double mad = median(dev);
  return std::max(opt.outlier_ratio * m, m + opt.outlier_sigma * 1.4826 * mad);
}

std::vector<cv::Point3f> board_points(const BoardSpec& b) {
  std::vector<cv::Point3f> pts;
  pts.reserve(static_cast<std::size_t>(b.cols * b.rows));
  for (int r = 0; r < b.rows; ++r)
    for (int c = 0; c < b.cols; ++c)
      pts.emplace_back(static_cast<float>(c * b.square_mm), static_cast<float>(r * b.square_mm), 0.f);
  return pts;
}

struct ZhangRun {
  cv::Matx33d K;
  cv::Mat dist;  // 1 x 5
  double rms = 0;
  std::vector<double> view_rms;
  std::array<double, 9> stddev{};
};

ZhangRun run_zhang(const std::vector<const View*>& views, cv::Size size, const BoardSpec& board) {
  const std::vector<cv::Point3f> obj = board_points(board);
  std::vector<std::vector<cv::Point3f>> object(views.size(), obj);
  std::vector<std::vector<cv::Point2f>> image;
  image.reserve(views.size());
  for (const View* v : views) image.push_back(v->corners);
  ZhangRun r;
  cv::Mat K, dist, std_int, std_ext, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  // flags 0: fx, fy, cx, cy free, zero skew, the 5-term model k1 k2 p1 p2 k3.
  r.rms = cv::calibrateCamera(object, image, size, K, dist, rvecs, tvecs, std_int, std_ext, per_view, 0,
                              cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12));
  r.K = cv::Matx33d(K);
  dist.reshape(1, 1).convertTo(r.dist, CV_64F);
  CV_Assert(r.dist.cols >= 5);
  r.dist = r.dist.colRange(0, 5).clone();
  for (int i = 0; i < 9; ++i) r.stddev[static_cast<std::size_t>(i)] = std_int.at<double>(i);
  r.view_rms.resize(views.size());
  for (std::size_t i = 0; i < views.size(); ++i) r.view_rms[i] = per_view.at<double>(static_cast<int>(i));
  return r;
}

// Reprojection RMS of a view under fixed intrinsics, with its own best pose.
double view_rms_under(const View& v, const ZhangRun& run, const BoardSpec& board) {
  const std::vector<cv::Point3f> obj = board_points(board);
  cv::Vec3d rvec, tvec;
  cv::solvePnP(obj, v.corners, run.K, run.dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
  std::vector<cv::Point2f> proj;
  cv::projectPoints(obj, rvec, tvec, run.K, run.dist, proj);
  double ss = 0;
  for (std::size_t i = 0; i < proj.size(); ++i) {
    const cv::Point2f d = proj[i] - v.corners[i];
    ss += static_cast<double>(d.dot(d));
  }
  return std::sqrt(ss / static_cast<double>(proj.size()));
}

}  // namespace

ViewSet load_views(const std::string& dir, const BoardSpec& board,
                   const std::function<void(const std::string& name, bool found)>& progress) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError("--images '" + dir + "': not a directory");
  std::string list_error;
  const auto listed = list_image_files(dir, kViewExtensions, &list_error);
  if (!listed) throw InputError("--images '" + dir + "': " + list_error);
  const std::vector<fs::path>& files = *listed;
  if (files.empty()) throw InputError("--images '" + dir + "': no images (png, bmp, tif, jpg, pgm) in this directory");

  ViewSet set;
  std::map<std::pair<int, int>, std::vector<std::string>> by_size;
  for (const fs::path& f : files) {
    const std::string name = f.filename().string();
    const cv::Mat img = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
    if (img.empty()) {
      set.unreadable.push_back(name);
      continue;
    }
    ++set.images_total;
    by_size[{img.cols, img.rows}].push_back(name);
    if (by_size.size() > 1) continue;  // the run fails anyway: only collect sizes
    set.image_size = img.size();
    std::vector<cv::Point2f> corners = detect_corners(img, board);
    const bool found = !corners.empty();
    if (found) {
      if (set.views.empty()) set.first_image_path = f.string();
      set.views.push_back({name, std::move(corners)});
    } else {
      set.no_board.push_back(name);
    }
    if (progress) progress(name, found);
  }
  if (by_size.size() > 1) {
    std::string msg = "images differ in size (all views must come from the same camera mode):";
    for (const auto& [sz, names] : by_size)
      msg += fmt::format("\n  {} ({} file{}): {}", size_text({sz.first, sz.second}), names.size(),
                         names.size() == 1 ? "" : "s", join(names, 50));
    throw InputError(msg);
  }
  if (set.images_total == 0)
    throw InputError("--images '" + dir + "': none of the image files could be read: " + join(set.unreadable, 20));
  return set;
}

Coverage check_coverage(const std::vector<View>& views, cv::Size size, cv::Point2d pp, const CalibrationOptions& opt) {
  Coverage cov;
  const std::array<cv::Point2d, 4> img_corners{
      cv::Point2d{0, 0}, {size.width - 1.0, 0}, {size.width - 1.0, size.height - 1.0}, {0, size.height - 1.0}};
  cov.corner_gap_px.fill(std::numeric_limits<double>::infinity());
  double max_r = 0, max_corner_r = 0;
  for (const auto& c : img_corners) max_corner_r = std::max(max_corner_r, cv::norm(c - pp));
  for (const View& v : views) {
    std::array<bool, 9> hit{};
    for (const cv::Point2f& pf : v.corners) {
      const cv::Point2d p(pf.x, pf.y);
      const int gx = std::clamp(static_cast<int>(3 * p.x / size.width), 0, 2);
      const int gy = std::clamp(static_cast<int>(3 * p.y / size.height), 0, 2);
      hit[static_cast<std::size_t>(gy * 3 + gx)] = true;
      for (std::size_t k = 0; k < 4; ++k)
        cov.corner_gap_px[k] = std::min(cov.corner_gap_px[k], cv::norm(p - img_corners[k]));
      max_r = std::max(max_r, cv::norm(p - pp));
    }
    for (std::size_t k = 0; k < 9; ++k) cov.region_views[k] += hit[k] ? 1 : 0;
  }
  cov.radial_reach = max_corner_r > 0 ? max_r / max_corner_r : 0;

  const double zone = opt.corner_zone * 0.5 * std::hypot(size.width, size.height);
  std::vector<std::string> far;
  for (std::size_t k = 0; k < 4; ++k)
    if (cov.corner_gap_px[k] > zone)
      far.push_back(fmt::format("{} (nearest corner {:.0f} px away)", Coverage::kCornerNames[k], cov.corner_gap_px[k]));
  if (!far.empty())
    cov.warnings.push_back(fmt::format(
        "board corners do not reach the image corners, where distortion is largest: {}; add views with the board "
        "pushed into {} (within {:.0f} px)",
        join(far), far.size() == 1 ? "that corner" : "those corners", zone));
  std::vector<std::string> thin;
  for (std::size_t k = 0; k < 9; ++k)
    if (cov.region_views[k] < opt.min_region_views)
      thin.push_back(fmt::format("{} ({} view{})", Coverage::kRegionNames[k], cov.region_views[k],
                                 cov.region_views[k] == 1 ? "" : "s"));
  if (!thin.empty())
    cov.warnings.push_back(fmt::format("image regions with fewer than {} views: {}", opt.min_region_views, join(thin)));
  return cov;
}

CalibrationResult calibrate_views(const std::vector<View>& views, cv::Size size, const BoardSpec& board,
                                  const CalibrationOptions& opt) {
  const int need = std::max(opt.min_views, 3);
  if (static_cast<int>(views.size()) < need)
    throw InputError(fmt::format("only {} usable view{} (images with the whole {} board found); at least {} are needed",
                                 views.size(), views.size() == 1 ? "" : "s", to_string(board), need));
  for (const View& v : views)
    if (v.corners.size() != static_cast<std::size_t>(board.cols * board.rows))
      throw InputError(fmt::format("view {}: {} corners, the {} board has {}", v.name, v.corners.size(),
                                   to_string(board), board.cols * board.rows));

  CalibrationResult res;
  res.board = board;
  res.date = utc_now_iso8601();
  std::vector<const View*> all;
  for (const View& v : views) all.push_back(&v);
  ZhangRun run = run_zhang(all, size, board);
  res.outlier_threshold_px = outlier_threshold(run.view_rms, opt);
  res.views.resize(views.size());
  for (std::size_t i = 0; i < views.size(); ++i)
    res.views[i] = {views[i].name, run.view_rms[i], run.view_rms[i] > res.outlier_threshold_px, true};

  std::vector<const View*> kept;
  for (std::size_t i = 0; i < views.size(); ++i)
    if (!(opt.reject_outliers && res.views[i].outlier)) kept.push_back(&views[i]);
  if (kept.size() != views.size()) {
    if (static_cast<int>(kept.size()) < need)
      throw InputError(fmt::format("after rejecting {} outlier view{} only {} remain; at least {} are needed",
                                   views.size() - kept.size(), views.size() - kept.size() == 1 ? "" : "s", kept.size(),
                                   need));
    run = run_zhang(kept, size, board);
    std::size_t j = 0;
    for (std::size_t i = 0; i < views.size(); ++i) {
      if (res.views[i].outlier) {
        res.views[i].used = false;
        res.views[i].rms_px = view_rms_under(views[i], run, board);
      } else {
        res.views[i].rms_px = run.view_rms[j++];
      }
    }
  }

  res.camera.fx = run.K(0, 0);
  res.camera.fy = run.K(1, 1);
  res.camera.cx = run.K(0, 2);
  res.camera.cy = run.K(1, 2);
  for (int i = 0; i < 5; ++i) res.camera.dist[static_cast<std::size_t>(i)] = run.dist.at<double>(i);
  res.camera.image_size = size;
  res.rms_px = run.rms;
  for (std::size_t i = 0; i < 4; ++i) res.std_intrinsics[i] = run.stddev[i];
  for (std::size_t i = 0; i < 5; ++i) res.std_dist[i] = run.stddev[4 + i];
  res.views_used = static_cast<int>(kept.size());
  std::vector<View> used;
  for (const View* v : kept) used.push_back(*v);
  res.coverage = check_coverage(used, size, {res.camera.cx, res.camera.cy}, opt);
  return res;
}

CalibrationResult calibrate_views(const ViewSet& set, const BoardSpec& board, const CalibrationOptions& opt) {
  CalibrationResult r = calibrate_views(set.views, set.image_size, board, opt);
  r.images_total = set.images_total;
  r.no_board = set.no_board;
  r.unreadable = set.unreadable;
  return r;
}

std::string to_yaml(const CalibrationResult& r) {
  const CameraModel& c = r.camera;
  YAML::Emitter out;
  out << YAML::Comment(
      fmt::format("sphered-calibrate {}, {}. Point calibration_file: here; sphered reads only "
                  "'calibration:', 'metadata:' is for people.",
                  kVersion, r.date));
  out << YAML::BeginMap;
  out << YAML::Key << "calibration" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "camera_matrix" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  out << YAML::Flow << exact({c.fx, 0.0, c.cx});
  out << YAML::Flow << exact({0.0, c.fy, c.cy});
  out << YAML::Flow << exact({0.0, 0.0, 1.0});
  out << YAML::EndSeq;
  out << YAML::Key << "dist_coeffs" << YAML::Value << YAML::Flow
      << exact(std::vector<double>(c.dist.begin(), c.dist.end()));
  out << YAML::Comment("k1, k2, p1, p2, k3");
  const cv::Size sz = c.image_size.value_or(cv::Size());
  out << YAML::Key << "image_size" << YAML::Value << YAML::Flow << std::vector<int>{sz.width, sz.height};
  out << YAML::EndMap;

  out << YAML::Key << "metadata" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "tool" << YAML::Value << fmt::format("sphered-calibrate {}", kVersion);
  out << YAML::Key << "date" << YAML::Value << r.date;
  out << YAML::Key << "board" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "inner_corners" << YAML::Value << to_string(r.board);
  out << YAML::Key << "square_mm" << YAML::Value << short6(r.board.square_mm) << YAML::EndMap;
  out << YAML::Key << "images_read" << YAML::Value << r.images_total;
  out << YAML::Key << "images_without_board" << YAML::Value << YAML::Flow << r.no_board;
  if (!r.unreadable.empty()) out << YAML::Key << "images_unreadable" << YAML::Value << YAML::Flow << r.unreadable;
  out << YAML::Key << "views_used" << YAML::Value << r.views_used;
  out << YAML::Key << "rms_reprojection_px" << YAML::Value << short6(r.rms_px);
  out << YAML::Key << "std_dev" << YAML::Value << YAML::Flow << YAML::BeginMap;
  const char* names[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (std::size_t i = 0; i < 9; ++i)
    out << YAML::Key << names[i] << YAML::Value << short6(i < 4 ? r.std_intrinsics[i] : r.std_dist[i - 4]);
  out << YAML::EndMap;
  out << YAML::Key << "outlier_threshold_px" << YAML::Value << short6(r.outlier_threshold_px);
  out << YAML::Key << "views" << YAML::Value << YAML::BeginSeq;
  for (const ViewError& v : r.views) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "image" << YAML::Value << v.name << YAML::Key << "rms_px"
        << YAML::Value << short6(v.rms_px) << YAML::Key << "outlier" << YAML::Value << v.outlier << YAML::Key << "used"
        << YAML::Value << v.used << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "coverage" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "region_views" << YAML::Value << YAML::Flow << YAML::BeginMap;
  for (std::size_t k = 0; k < 9; ++k)
    out << YAML::Key << Coverage::kRegionNames[k] << YAML::Value << r.coverage.region_views[k];
  out << YAML::EndMap;
  out << YAML::Key << "corner_gap_px" << YAML::Value << YAML::Flow << YAML::BeginMap;
  for (std::size_t k = 0; k < 4; ++k)
    out << YAML::Key << Coverage::kCornerNames[k] << YAML::Value << fmt::format("{:.1f}", r.coverage.corner_gap_px[k]);
  out << YAML::EndMap;
  out << YAML::Key << "radial_reach" << YAML::Value << fmt::format("{:.3f}", r.coverage.radial_reach);
  out << YAML::Key << "warnings" << YAML::Value << r.coverage.warnings;
  out << YAML::EndMap;
  out << YAML::EndMap;
  out << YAML::EndMap;
  if (!out.good()) throw std::runtime_error(std::string("YAML emitter: ") + out.GetLastError());
  return std::string(out.c_str()) + "\n";
}

void write_yaml(const std::string& path, const CalibrationResult& r) {
  const std::string text = to_yaml(r);
  // Write beside the target and rename, so a daemon reading the file never
  // sees half of it.
  const fs::path target(path);
  const fs::path tmp = target.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot write '" + tmp.string() + "'");
    f << text;
    f.close();
    if (!f) throw std::runtime_error("error writing '" + tmp.string() + "'");
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot replace '" + path + "': " + ec.message());
  }
}

std::string summary(const CalibrationResult& r) {
  std::ostringstream s;
  const CameraModel& c = r.camera;
  const cv::Size sz = c.image_size.value_or(cv::Size());
  s << fmt::format("calibrated from {} view{} of {} image{} ({}; board {} inner corners, {} mm squares)\n",
                   r.views_used, r.views_used == 1 ? "" : "s", r.images_total, r.images_total == 1 ? "" : "s",
                   size_text(sz), to_string(r.board), r.board.square_mm);
  if (!r.no_board.empty()) s << fmt::format("  no board found (skipped): {}\n", join(r.no_board));
  if (!r.unreadable.empty()) s << fmt::format("  unreadable (skipped): {}\n", join(r.unreadable));
  s << fmt::format("  fx = {:.4f} +- {:.4f} px\n  fy = {:.4f} +- {:.4f} px\n", c.fx, r.std_intrinsics[0], c.fy,
                   r.std_intrinsics[1]);
  s << fmt::format("  cx = {:.4f} +- {:.4f} px\n  cy = {:.4f} +- {:.4f} px\n", c.cx, r.std_intrinsics[2], c.cy,
                   r.std_intrinsics[3]);
  const char* dn[] = {"k1", "k2", "p1", "p2", "k3"};
  for (std::size_t i = 0; i < 5; ++i) s << fmt::format("  {} = {:.6g} +- {:.2g}\n", dn[i], c.dist[i], r.std_dist[i]);
  s << fmt::format("RMS reprojection error: {:.4f} px\n", r.rms_px);
  s << fmt::format("per-view RMS (px); 'far above the rest' means > {:.4f} px:\n", r.outlier_threshold_px);
  int flagged_used = 0;
  for (const ViewError& v : r.views) {
    s << fmt::format(
        "  {:<32} {:8.4f}{}\n", v.name, v.rms_px,
        v.outlier ? (v.used ? "  OUTLIER (kept; --reject-outliers drops it)" : "  OUTLIER (rejected)") : "");
    flagged_used += (v.outlier && v.used) ? 1 : 0;
  }
  s << "coverage (views per region of a 3 x 3 grid):\n";
  for (int row = 0; row < 3; ++row) {
    s << " ";
    for (int col = 0; col < 3; ++col) {
      const auto k = static_cast<std::size_t>(row * 3 + col);
      s << fmt::format(" {:>12} {:3}", Coverage::kRegionNames[k], r.coverage.region_views[k]);
    }
    s << "\n";
  }
  s << fmt::format("  corners reach {:.0f} % of the way from the principal point to the farthest image corner\n",
                   100 * r.coverage.radial_reach);
  for (const std::string& w : r.coverage.warnings) s << "  WARNING: " << w << "\n";
  if (flagged_used > 0)
    s << fmt::format(
        "  WARNING: {} view{} far above the rest kept in the calibration; check {} or rerun with "
        "--reject-outliers\n",
        flagged_used, flagged_used == 1 ? "" : "s", flagged_used == 1 ? "it" : "them");
  return s.str();
}

cv::Mat undistort_preview(const cv::Mat& image, const CameraModel& camera) {
  cv::Mat out;
  cv::undistort(image, out, cv::Mat(camera.K()), cv::Mat(1, 5, CV_64F, const_cast<double*>(camera.dist.data())));
  return out;
}

}  // namespace sphered::calib
