#pragma once
// camera.backend: folder — plays the images of a folder as if they came from a
// live camera, at camera.fps (demos, soak tests).
//
// The folder is listed (file names in byte order; .png .pgm .pnm .tif .tiff
// .bmp .jpg .jpeg) at start and again at the start of every pass, so files
// added or removed while running are picked up. A file that cannot be decoded
// is delivered as a corrupt frame (counted, status + reason) and the loop goes
// on. With camera.folder.loop false the source stops delivering after one pass
// (next() then only times out), which is what a stalled camera looks like.
// A missing folder at start() is a StartupError; a folder that disappears
// later is a camera error ("folder_unreadable") and delivery pauses until it
// is back.
//
// Threading: the FrameSource rules (capture thread); stats() from any thread.
#include <filesystem>
#include <mutex>
#include <vector>

#include "capture/pacer.hpp"
#include "capture/camera_config.hpp"
#include "sphered/capture/frame_source.hpp"

namespace sphered::capture {

class FolderSource final : public FrameSource {
 public:
  explicit FolderSource(const CameraConfig& cfg);
  std::string describe() const override;
  void start() override;
  std::optional<Frame> next(std::chrono::milliseconds timeout) override;
  void reopen() override;
  void stop() override;
  SourceStats stats() const override;

 private:
  bool relist();
  void camera_error(const std::string& kind, const std::string& text);

  FolderConfig cfg_;
  double fps_;
  FramePacer pacer_;
  bool started_ = false;
  bool finished_ = false;  // loop: false and the pass is over
  bool passed_once_ = false;
  std::vector<std::filesystem::path> files_;
  std::size_t index_ = 0;
  std::uint64_t seq_ = 0;
  mutable std::mutex mu_;  // guards stats_
  SourceStats stats_;
};

}  // namespace sphered::capture
