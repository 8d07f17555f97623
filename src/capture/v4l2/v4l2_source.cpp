#include "capture/v4l2/v4l2_source.hpp"
#include "capture/frame_source_factory.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "sphered/error.hpp"

namespace sphered::capture {

// The fd and its mmapped buffers. Shared by the source and by every Frame that
// wraps a buffer, so an unmap can never pull pixels from under the pipeline:
// the mappings go (and the fd closes) when the last of them lets go.
struct V4l2BufferSet {
  struct Buf {
    void* ptr = MAP_FAILED;
    std::size_t len = 0;
  };
  std::shared_ptr<V4l2Io> io;
  int fd = -1;
  std::mutex mu;           // serialises ioctls on fd across threads
  bool streaming = false;  // under mu: false once STREAMOFF was issued
  std::vector<Buf> bufs;

  V4l2BufferSet(std::shared_ptr<V4l2Io> i, int f) : io(std::move(i)), fd(f) {}
  V4l2BufferSet(const V4l2BufferSet&) = delete;
  V4l2BufferSet& operator=(const V4l2BufferSet&) = delete;

  int xioctl(unsigned long req, void* arg) {
    std::lock_guard lk(mu);
    return xioctl_locked(req, arg);
  }
  int xioctl_locked(unsigned long req, void* arg) {
    int r;
    do r = io->ioctl(fd, req, arg);
    while (r < 0 && errno == EINTR);
    return r;
  }
  // Hands buffer `index` back to the driver (any thread), unless streaming stopped.
  void queue(unsigned index) {
    std::lock_guard lk(mu);
    if (!streaming) return;
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = index;
    if (xioctl_locked(VIDIOC_QBUF, &b) < 0)
      spdlog::warn("v4l2: QBUF of buffer {} failed: {}", index, std::strerror(errno));
  }
  void stream_off() {
    std::lock_guard lk(mu);
    if (!streaming) return;
    streaming = false;
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl_locked(VIDIOC_STREAMOFF, &type) < 0) spdlog::debug("v4l2: STREAMOFF failed: {}", std::strerror(errno));
  }
  ~V4l2BufferSet() {
    stream_off();
    for (auto& b : bufs)
      if (b.ptr != MAP_FAILED) io->munmap(b.ptr, b.len);
    if (!bufs.empty()) {
      // Free the driver's buffers explicitly (closing the fd would too).
      v4l2_requestbuffers rb{};
      rb.count = 0;
      rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      rb.memory = V4L2_MEMORY_MMAP;
      xioctl(VIDIOC_REQBUFS, &rb);
    }
    if (fd >= 0) io->close(fd);
  }
};

namespace {

std::string fourcc_to_text(std::uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[static_cast<std::size_t>(i)] = static_cast<char>((f >> (8 * i)) & 0xff);
  return s;
}

// Preference order of camera.pixel_format auto: no conversion first.
constexpr std::uint32_t kFormats[] = {V4L2_PIX_FMT_GREY,   V4L2_PIX_FMT_YUYV,   V4L2_PIX_FMT_UYVY,
                                      V4L2_PIX_FMT_NV12,   V4L2_PIX_FMT_NV21,   V4L2_PIX_FMT_YUV420,
                                      V4L2_PIX_FMT_YVU420, V4L2_PIX_FMT_SBGGR8, V4L2_PIX_FMT_SGBRG8,
                                      V4L2_PIX_FMT_SGRBG8, V4L2_PIX_FMT_SRGGB8};

bool wraps_y_plane(std::uint32_t f) {
  return f == V4L2_PIX_FMT_GREY || f == V4L2_PIX_FMT_NV12 || f == V4L2_PIX_FMT_NV21 || f == V4L2_PIX_FMT_YUV420 ||
         f == V4L2_PIX_FMT_YVU420;
}

int bayer_to_gray_code(std::uint32_t f) {
  // OpenCV names a Bayer pattern by the second row's second and third pixel,
  // V4L2 by the first 2x2 block: BGGR is OpenCV's RG, and so on.
  switch (f) {
    case V4L2_PIX_FMT_SBGGR8: return cv::COLOR_BayerRG2GRAY;
    case V4L2_PIX_FMT_SGBRG8: return cv::COLOR_BayerGR2GRAY;
    case V4L2_PIX_FMT_SGRBG8: return cv::COLOR_BayerGB2GRAY;
    case V4L2_PIX_FMT_SRGGB8: return cv::COLOR_BayerBG2GRAY;
    default: return -1;
  }
}

std::int64_t timeval_ns(const timeval& tv) {
  return static_cast<std::int64_t>(tv.tv_sec) * 1'000'000'000 + static_cast<std::int64_t>(tv.tv_usec) * 1000;
}

}  // namespace

V4l2Source::V4l2Source(const CameraConfig& cfg, std::shared_ptr<V4l2Io> io) : cfg_(cfg), io_(std::move(io)) {}

V4l2Source::~V4l2Source() { stop(); }

std::string V4l2Source::describe() const {
  if (fourcc_text_.empty()) return "v4l2 " + cfg_.v4l2.device;
  return fmt::format("v4l2 {} {} {}x{}", cfg_.v4l2.device, fourcc_text_, width_, height_);
}

void V4l2Source::error(const std::string& kind, const std::string& text) {
  std::lock_guard lk(mu_);
  ++stats_.errors[kind];
  stats_.last_error = text;
}

namespace {

// The steps of bringing a device up. Each throws StartupError naming the device
// and the step; `set` owns the fd, so an early exit closes it.
[[noreturn]] void open_failed(const std::string& dev, const std::string& what) {
  throw StartupError(fmt::format("v4l2 {}: {}", dev, what));
}

void check_capabilities(V4l2BufferSet& set, const std::string& dev) {
  v4l2_capability cap{};
  if (set.xioctl(VIDIOC_QUERYCAP, &cap) < 0)
    open_failed(dev, fmt::format("not a V4L2 device (QUERYCAP: {})", std::strerror(errno)));
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) open_failed(dev, "not a video capture device");
  if (!(caps & V4L2_CAP_STREAMING)) open_failed(dev, "does not support streaming I/O");
}

// camera.pixel_format among what the driver offers (auto: the first of kFormats).
std::uint32_t choose_format(V4l2BufferSet& set, const std::string& dev, const std::string& wanted) {
  std::vector<std::uint32_t> offered;
  for (std::uint32_t i = 0;; ++i) {
    v4l2_fmtdesc d{};
    d.index = i;
    d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (set.xioctl(VIDIOC_ENUM_FMT, &d) < 0) break;  // EINVAL ends the list
    offered.push_back(d.pixelformat);
  }
  std::string offered_text;
  for (auto f : offered) offered_text += (offered_text.empty() ? "" : ", ") + fourcc_to_text(f);
  const auto is_offered = [&](std::uint32_t f) {
    return std::find(offered.begin(), offered.end(), f) != offered.end();
  };
  if (wanted == "auto") {
    for (auto f : kFormats)
      if (is_offered(f)) return f;
    open_failed(dev, "offers no 8-bit format sphered reads (offered: " + offered_text + ")");
  }
  std::uint32_t chosen = 0;
  for (auto f : kFormats)
    if (fourcc_to_text(f) == wanted) chosen = f;
  if (!is_offered(chosen))
    open_failed(dev, "camera.pixel_format " + wanted + " not offered (offered: " + offered_text + ")");
  return chosen;
}

// S_FMT with the chosen format and camera.roi's size; the driver's answer.
v4l2_format set_format(V4l2BufferSet& set, const std::string& dev, std::uint32_t chosen, const V4l2Config& c) {
  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (set.xioctl(VIDIOC_G_FMT, &fmt) < 0) open_failed(dev, fmt::format("G_FMT: {}", std::strerror(errno)));
  fmt.fmt.pix.pixelformat = chosen;
  if (c.width > 0) fmt.fmt.pix.width = static_cast<std::uint32_t>(c.width);
  if (c.height > 0) fmt.fmt.pix.height = static_cast<std::uint32_t>(c.height);
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  fmt.fmt.pix.bytesperline = 0;  // let the driver choose the stride
  if (set.xioctl(VIDIOC_S_FMT, &fmt) < 0)
    open_failed(dev, fmt::format("S_FMT {}: {}", fourcc_to_text(chosen), std::strerror(errno)));
  if (fmt.fmt.pix.pixelformat != chosen)
    open_failed(dev, "driver replaced " + fourcc_to_text(chosen) + " with " + fourcc_to_text(fmt.fmt.pix.pixelformat));
  if ((c.width > 0 && fmt.fmt.pix.width != static_cast<std::uint32_t>(c.width)) ||
      (c.height > 0 && fmt.fmt.pix.height != static_cast<std::uint32_t>(c.height)))
    open_failed(dev, fmt::format("camera.roi size {}x{} refused; the driver offers {}x{}", c.width, c.height,
                                 fmt.fmt.pix.width, fmt.fmt.pix.height));
  return fmt;
}

// camera.frame_rate_hz where the driver has a frame interval; a refusal is a warning.
void set_frame_rate(V4l2BufferSet& set, const std::string& dev, double rate_hz) {
  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (set.xioctl(VIDIOC_G_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator = static_cast<std::uint32_t>(std::lround(rate_hz * 1000));
    if (set.xioctl(VIDIOC_S_PARM, &parm) < 0)
      spdlog::warn("v4l2 {}: cannot set {} fps: {}", dev, rate_hz, std::strerror(errno));
  }
}

// REQBUFS, QUERYBUF, mmap and QBUF of camera.buffer_count buffers of at least
// `min_size` bytes; returns how many the driver granted.
std::uint32_t map_buffers(V4l2BufferSet& set, V4l2Io& io, const std::string& dev, int fd, int count,
                          std::uint32_t min_size) {
  v4l2_requestbuffers rb{};
  rb.count = static_cast<std::uint32_t>(count);
  rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  rb.memory = V4L2_MEMORY_MMAP;
  if (set.xioctl(VIDIOC_REQBUFS, &rb) < 0) open_failed(dev, fmt::format("REQBUFS (mmap): {}", std::strerror(errno)));
  if (rb.count < 2) open_failed(dev, fmt::format("driver granted only {} buffer(s)", rb.count));
  set.bufs.resize(rb.count);
  for (std::uint32_t i = 0; i < rb.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (set.xioctl(VIDIOC_QUERYBUF, &b) < 0) open_failed(dev, fmt::format("QUERYBUF {}: {}", i, std::strerror(errno)));
    if (b.length < min_size)
      open_failed(dev, fmt::format("buffer {} holds {} bytes, a frame needs {}", i, b.length, min_size));
    void* p = io.mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, static_cast<off_t>(b.m.offset));
    if (p == MAP_FAILED) open_failed(dev, fmt::format("mmap of buffer {}: {}", i, std::strerror(errno)));
    set.bufs[i] = {p, b.length};
    if (set.xioctl(VIDIOC_QBUF, &b) < 0) open_failed(dev, fmt::format("QBUF {}: {}", i, std::strerror(errno)));
  }
  return rb.count;
}

}  // namespace

V4l2Source::OpenResult V4l2Source::open_device() {
  const std::string& dev = cfg_.v4l2.device;
  const int fd = io_->open(dev.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    error("open_failed", fmt::format("cannot open {}: {}", dev, std::strerror(e)));
    return OpenResult::absent;
  }
  auto set = std::make_shared<V4l2BufferSet>(io_, fd);  // closes fd on every early exit

  check_capabilities(*set, dev);
  const std::uint32_t chosen = choose_format(*set, dev, cfg_.v4l2.pixel_format);
  const v4l2_format fmt = set_format(*set, dev, chosen, cfg_.v4l2);
  const bool packed = chosen == V4L2_PIX_FMT_YUYV || chosen == V4L2_PIX_FMT_UYVY;
  const std::uint32_t min_stride = fmt.fmt.pix.width * (packed ? 2u : 1u);
  const std::uint32_t stride = std::max(fmt.fmt.pix.bytesperline, min_stride);
  const std::uint32_t min_size = stride * fmt.fmt.pix.height;
  set_frame_rate(*set, dev, cfg_.v4l2.frame_rate_hz);
  const std::uint32_t buffers = map_buffers(*set, *io_, dev, fd, cfg_.v4l2.buffer_count, min_size);

  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (set->xioctl(VIDIOC_STREAMON, &type) < 0) open_failed(dev, fmt::format("STREAMON: {}", std::strerror(errno)));
  {
    std::lock_guard lk(set->mu);
    set->streaming = true;
  }
  fourcc_ = chosen;
  fourcc_text_ = fourcc_to_text(chosen);
  width_ = static_cast<int>(fmt.fmt.pix.width);
  height_ = static_cast<int>(fmt.fmt.pix.height);
  stride_ = static_cast<int>(stride);
  sizeimage_ = std::max(fmt.fmt.pix.sizeimage, min_size);
  have_driver_seq_ = false;
  set_ = std::move(set);
  spdlog::info("v4l2: {} streaming {} {}x{} (stride {}), {} buffers", dev, fourcc_text_, width_, height_, stride_,
               buffers);
  std::lock_guard lk(mu_);
  stats_.connected = true;
  return OpenResult::ok;
}

void V4l2Source::close_device() {
  if (!set_) return;
  set_->stream_off();
  set_.reset();  // unmapped and closed now, or when the last in-flight frame dies
  std::lock_guard lk(mu_);
  stats_.connected = false;
}

void V4l2Source::lost(const std::string& why) {
  error("device_lost", why);
  spdlog::warn("v4l2: {}: {}; reopening with backoff", cfg_.v4l2.device, why);
  close_device();
  was_lost_ = true;
  backoff_ms_ = 100;
  retry_at_ns_ = now_monotonic_ns() + std::int64_t{backoff_ms_} * 1'000'000;
}

void V4l2Source::start() {
  if (started_) return;
  started_ = true;
  if (open_device() == OpenResult::absent) {
    // Absent is not fatal: next() keeps trying (the udev rule may be late).
    spdlog::warn("v4l2: {}; retrying", stats().last_error);
    retry_at_ns_ = now_monotonic_ns();
  }
}

V4l2Source::OpenResult V4l2Source::reopen_device() {
  try {
    return open_device();
  } catch (const StartupError& e) {
    // At start-up this would be fatal; a device that comes back broken is retried.
    error("reopen_failed", e.what());
    return OpenResult::absent;
  }
}

std::optional<Frame> V4l2Source::next(std::chrono::milliseconds timeout) {
  const std::int64_t deadline =
      now_monotonic_ns() + std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
  if (!started_) return std::nullopt;
  if (!set_) {
    const std::int64_t now = now_monotonic_ns();
    if (now < retry_at_ns_) {
      std::this_thread::sleep_for(std::chrono::nanoseconds(std::min(retry_at_ns_, deadline) - now));
      if (now_monotonic_ns() < retry_at_ns_) return std::nullopt;
    }
    if (reopen_device() != OpenResult::ok) {
      retry_at_ns_ = now_monotonic_ns() + std::int64_t{backoff_ms_} * 1'000'000;
      backoff_ms_ = std::min(backoff_ms_ * 2, cfg_.reconnect_backoff_max_ms);
      return std::nullopt;
    }
    backoff_ms_ = 100;
    if (was_lost_) {
      was_lost_ = false;
      std::lock_guard lk(mu_);
      ++stats_.reconnects;
    }
  }
  for (;;) {
    const std::int64_t left_ns = deadline - now_monotonic_ns();
    if (left_ns <= 0) break;
    pollfd p{set_->fd, POLLIN, 0};
    const int r = io_->poll(&p, 1, static_cast<int>((left_ns + 999'999) / 1'000'000));
    if (r < 0) {
      if (errno == EINTR) continue;
      lost(fmt::format("poll: {}", std::strerror(errno)));
      return std::nullopt;
    }
    if (r == 0) break;
    if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
      lost("device reported an error (POLLERR/POLLHUP)");
      return std::nullopt;
    }
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (set_->xioctl(VIDIOC_DQBUF, &b) < 0) {
      const int e = errno;
      if (e == EAGAIN) continue;  // woken without a buffer ready
      if (e == EIO) {
        // A transient transfer problem; the driver keeps the buffer.
        error("dequeue_io_error", "DQBUF: I/O error");
        continue;
      }
      lost(fmt::format("DQBUF: {}", std::strerror(e)));
      return std::nullopt;
    }
    if (b.index >= set_->bufs.size()) {
      error("bad_buffer_index", fmt::format("driver returned buffer index {}", b.index));
      continue;
    }
    return make_frame(b.index, b);
  }
  std::lock_guard lk(mu_);
  ++stats_.timeouts;
  return std::nullopt;
}

Frame V4l2Source::make_frame(unsigned index, const v4l2_buffer& b) {
  Frame f;
  const std::int64_t mono = now_monotonic_ns(), real = now_realtime_ns();
  f.meta.sequence = seq_++;
  f.meta.t_monotonic_ns = mono;
  f.meta.t_realtime_ns = real;
  if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
    // The driver's capture time (CLOCK_MONOTONIC) expressed on the realtime clock.
    const std::int64_t ts = timeval_ns(b.timestamp);
    if (ts > 0 && ts <= mono) f.meta.t_realtime_ns = real - (mono - ts);
  }
  std::uint64_t dropped_by_driver = 0;
  if (!have_driver_seq_) {
    driver_seq_ = b.sequence;
    have_driver_seq_ = true;
  } else {
    const std::uint32_t delta = b.sequence - static_cast<std::uint32_t>(driver_seq_);  // wraps correctly
    driver_seq_ += delta;
    if (delta > 1) dropped_by_driver = delta - 1;
  }
  f.meta.source_frame_id = driver_seq_;

  auto set = set_;
  const auto requeue_now = [&] { set->queue(index); };
  const bool error_flag = (b.flags & V4L2_BUF_FLAG_ERROR) != 0;
  if (error_flag || b.bytesused < sizeimage_) {
    f.meta.status = FrameStatus::incomplete;
    f.meta.error = error_flag ? "driver flagged the buffer (V4L2_BUF_FLAG_ERROR)"
                              : fmt::format("short frame: {} of {} bytes", b.bytesused, sizeimage_);
    requeue_now();
  } else {
    void* ptr = set->bufs[index].ptr;
    if (wraps_y_plane(fourcc_)) {
      f.image = cv::Mat(height_, width_, CV_8UC1, ptr, static_cast<std::size_t>(stride_));
      // No copy: the buffer goes back to the driver when the last Frame copy dies.
      f.keepalive = std::shared_ptr<void>(static_cast<void*>(set.get()), [set, index](void*) { set->queue(index); });
    } else if (fourcc_ == V4L2_PIX_FMT_YUYV || fourcc_ == V4L2_PIX_FMT_UYVY) {
      const cv::Mat packed(height_, width_, CV_8UC2, ptr, static_cast<std::size_t>(stride_));
      cv::extractChannel(packed, f.image, fourcc_ == V4L2_PIX_FMT_YUYV ? 0 : 1);
      requeue_now();
    } else {
      const cv::Mat raw(height_, width_, CV_8UC1, ptr, static_cast<std::size_t>(stride_));
      cv::cvtColor(raw, f.image, bayer_to_gray_code(fourcc_));
      requeue_now();
    }
  }
  std::lock_guard lk(mu_);
  ++stats_.frames;
  if (dropped_by_driver) stats_.errors["driver_dropped"] += dropped_by_driver;
  if (f.meta.status == FrameStatus::incomplete) {
    ++stats_.incomplete;
    ++stats_.errors[error_flag ? "buffer_error" : "short_frame"];
    stats_.last_error = f.meta.error;
  }
  return f;
}

void V4l2Source::reopen() {
  if (!started_) return;
  spdlog::info("v4l2: reopening {}", cfg_.v4l2.device);
  close_device();
  if (reopen_device() != OpenResult::ok) {
    was_lost_ = true;
    retry_at_ns_ = now_monotonic_ns() + std::int64_t{backoff_ms_} * 1'000'000;
  }
}

void V4l2Source::stop() {
  if (!started_) return;
  started_ = false;
  close_device();
}

SourceStats V4l2Source::stats() const {
  std::lock_guard lk(mu_);
  return stats_;
}

}  // namespace sphered::capture

namespace sphered {
std::unique_ptr<FrameSource> make_v4l2_source(const CameraConfig& cfg) {
  return std::make_unique<capture::V4l2Source>(cfg, capture::system_v4l2_io());
}
}  // namespace sphered
