#pragma once
// camera.backend: v4l2 — mmap streaming from a V4L2 capture device.
//
// Formats: GREY is wrapped without a copy (the Frame's keepalive requeues the
// buffer when the last copy dies); the Y plane of NV12/NV21/YU12/YV12 likewise;
// YUYV/UYVY (luma extracted) and 8-bit Bayer (BA81/GBRG/GRBG/RGGB, converted
// to grey) are copied and the buffer requeued at once. camera.pixel_format
// auto picks the first offered in the order of V4l2Config::pixel_format.
//
// next(): poll() with the remaining timeout; EINTR and EAGAIN go back to
// waiting for the rest of the timeout; V4L2_BUF_FLAG_ERROR or a short
// bytesused gives an `incomplete` frame; gaps in the driver's sequence count
// as "driver_dropped". A vanished device (ENODEV, POLLERR, ...) is closed and
// reopened from next() with exponential backoff up to
// camera.reconnect_backoff_max_ms. stop() is STREAMOFF, then every buffer is
// unmapped and the fd closed as soon as no Frame uses a buffer any more.
//
// start() throws StartupError when the device exists but cannot work (not a
// streaming capture device, no usable format, size refused); an absent device
// is retried by next().
//
// Threading: the FrameSource rules; stats() from any thread.
#include <linux/videodev2.h>

#include <mutex>

#include "capture/v4l2/v4l2_io.hpp"
#include "capture/camera_config.hpp"
#include "sphered/capture/frame_source.hpp"

namespace sphered::capture {

struct V4l2BufferSet;  // fd + mmapped buffers, shared with in-flight frames

class V4l2Source final : public FrameSource {
 public:
  V4l2Source(const CameraConfig& cfg, std::shared_ptr<V4l2Io> io);
  ~V4l2Source() override;

  std::string describe() const override;
  void start() override;
  std::optional<Frame> next(std::chrono::milliseconds timeout) override;
  void reopen() override;
  void stop() override;
  SourceStats stats() const override;

  // Negotiated format (valid once open): fourcc as text, size, stride.
  std::string pixel_format() const { return fourcc_text_; }
  int width() const { return width_; }
  int height() const { return height_; }

 private:
  enum class OpenResult { ok, absent };
  OpenResult open_device();    // throws StartupError on a device that cannot work
  OpenResult reopen_device();  // open_device() after start-up: errors reported, not thrown
  void close_device();
  void lost(const std::string& why);
  void error(const std::string& kind, const std::string& text);
  Frame make_frame(unsigned index, const v4l2_buffer& b);

  CameraConfig cfg_;
  std::shared_ptr<V4l2Io> io_;
  std::shared_ptr<V4l2BufferSet> set_;
  bool started_ = false;
  std::uint32_t fourcc_ = 0;
  std::string fourcc_text_;
  int width_ = 0, height_ = 0, stride_ = 0;
  std::uint32_t sizeimage_ = 0;
  std::uint64_t seq_ = 0;
  bool have_driver_seq_ = false;
  std::uint64_t driver_seq_ = 0;  // unwrapped
  std::int64_t retry_at_ns_ = 0;
  int backoff_ms_ = 100;
  bool was_lost_ = false;
  mutable std::mutex mu_;  // guards stats_
  SourceStats stats_;
};

}  // namespace sphered::capture
