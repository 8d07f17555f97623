#include "capture/folder/folder_source.hpp"
#include "capture/frame_source_factory.hpp"

#include <algorithm>
#include <system_error>
#include <thread>

#include <spdlog/spdlog.h>

#include "sphered/error.hpp"
#include "io/image_decode.hpp"
#include "io/image_files.hpp"

namespace sphered::capture {

namespace fs = std::filesystem;

FolderSource::FolderSource(const CameraConfig& cfg) : cfg_(cfg.folder), fps_(cfg.fps), pacer_(cfg.fps) {}

std::string FolderSource::describe() const {
  return fmt::format("folder '{}' @ {} fps{}", cfg_.path, fps_, cfg_.loop ? " (loop)" : " (one pass)");
}

void FolderSource::camera_error(const std::string& kind, const std::string& text) {
  std::lock_guard lk(mu_);
  ++stats_.errors[kind];
  stats_.last_error = text;
}

bool FolderSource::relist() {
  std::string err;
  auto files = list_image_files(cfg_.path, kFrameImageExtensions, &err, /*include_special=*/true);
  if (!files) {
    camera_error("folder_unreadable", err);
    std::lock_guard lk(mu_);
    stats_.connected = false;
    return false;
  }
  if (files->empty()) {
    camera_error("folder_empty", "no images in '" + cfg_.path + "'");
  }
  files_ = std::move(*files);
  index_ = 0;
  std::lock_guard lk(mu_);
  stats_.connected = !files_.empty();
  return !files_.empty();
}

void FolderSource::start() {
  if (started_) return;
  std::error_code ec;
  if (!fs::is_directory(cfg_.path, ec))
    throw StartupError("camera.folder.path '" + cfg_.path + "' is not a readable folder");
  started_ = true;
  finished_ = false;
  passed_once_ = false;
  if (!relist())
    spdlog::warn("folder: {}: waiting for images", cfg_.path);
  else
    spdlog::info("folder: {} image(s) in '{}'", files_.size(), cfg_.path);
  pacer_.reset();
}

std::optional<Frame> FolderSource::next(std::chrono::milliseconds timeout) {
  const auto count_timeout = [&] {
    std::lock_guard lk(mu_);
    ++stats_.timeouts;
  };
  if (!started_ || finished_) {
    // Nothing will come: behave like a camera that stopped sending.
    std::this_thread::sleep_for(timeout);
    count_timeout();
    return std::nullopt;
  }
  if (!pacer_.wait_due(timeout)) {
    count_timeout();
    return std::nullopt;
  }
  if (index_ >= files_.size()) {
    if (!files_.empty()) passed_once_ = true;
    if (passed_once_ && !cfg_.loop) {
      finished_ = true;
      spdlog::info("folder: one pass over '{}' done (camera.folder.loop is false)", cfg_.path);
      count_timeout();
      return std::nullopt;
    }
    if (!relist()) {
      // Try again one period later; the caller sees a timeout meanwhile.
      pacer_.advance();
      count_timeout();
      return std::nullopt;
    }
  }
  const fs::path file = files_[index_];
  Frame f;
  f.meta.sequence = seq_++;
  f.meta.source_frame_id = index_;
  f.meta.name = file.filename().string();
  ++index_;
  ImageLimits limits;
  limits.exact = cfg_.image_size;
  DecodedImage d = decode_image_file(file, limits);
  f.meta.t_realtime_ns = now_realtime_ns();
  f.meta.t_monotonic_ns = now_monotonic_ns();
  if (d.ok()) {
    f.image = std::move(d.image);
  } else {
    f.meta.status = FrameStatus::corrupt;
    f.meta.error = "'" + file.string() + "': " + d.error;
  }
  const bool overrun = pacer_.advance();
  std::lock_guard lk(mu_);
  ++stats_.frames;
  if (f.meta.status == FrameStatus::corrupt) {
    ++stats_.corrupt;
    ++stats_.errors["decode_failed"];
    stats_.last_error = f.meta.error;
  }
  if (overrun) ++stats_.errors["read_overrun"];
  return f;
}

void FolderSource::reopen() {
  spdlog::info("folder: reopen '{}'", cfg_.path);
  finished_ = false;
  passed_once_ = false;
  relist();
  pacer_.reset();
}

void FolderSource::stop() {
  started_ = false;
  files_.clear();
  std::lock_guard lk(mu_);
  stats_.connected = false;
}

SourceStats FolderSource::stats() const {
  std::lock_guard lk(mu_);
  return stats_;
}

}  // namespace sphered::capture

namespace sphered {
std::unique_ptr<FrameSource> make_folder_source(const CameraConfig& cfg) {
  return std::make_unique<capture::FolderSource>(cfg);
}
}  // namespace sphered
