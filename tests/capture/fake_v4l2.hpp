#pragma once
// A scripted V4L2 driver behind the V4l2Io seam: enough of the mmap streaming
// model (formats, REQBUFS/QUERYBUF/mmap/QBUF/DQBUF/STREAMON/STREAMOFF, poll)
// to drive V4l2Source's loop, with injectable EINTR / EAGAIN / errors and a
// record of every call. Thread-safe (the source requeues from other threads).
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "capture/v4l2/v4l2_io.hpp"

namespace sphered::capture::testing {

class FakeV4l2 final : public V4l2Io {
 public:
  // --- the device model (set before start) ---
  std::vector<std::uint32_t> formats{V4L2_PIX_FMT_GREY};
  std::uint32_t width = 64, height = 48;
  std::uint32_t stride_pad = 0;  // bytesperline = width * bpp + pad
  std::uint32_t max_buffers = 8;
  bool present = true;  // open() fails with ENOENT when false
  bool capture_cap = true;
  bool fixed_size = false;  // S_FMT keeps width/height whatever is asked

  // --- scripted faults ---
  int poll_eintr = 0;      // next N poll() calls fail with EINTR
  int dqbuf_eagain = 0;    // next N DQBUF calls fail with EAGAIN even with a frame ready
  int dqbuf_eintr = 0;     // next N DQBUF calls fail with EINTR
  bool unplugged = false;  // poll reports POLLERR, DQBUF ENODEV

  // Makes the driver fill the oldest queued buffer with `value` (GREY: every
  // pixel; YUYV: Y = value, U/V = 128) and mark it done. Returns false if no
  // buffer is queued (the frame is lost, like a real driver would).
  bool produce(std::uint8_t value, std::uint32_t flags = 0, std::uint32_t bytesused = 0, std::uint32_t seq_step = 1) {
    std::lock_guard lk(mu);
    if (!streaming || queued.empty()) return false;
    const unsigned idx = queued.front();
    queued.pop_front();
    Buf& b = bufs[idx];
    const std::uint32_t bpp = bytes_per_pixel();
    for (std::uint32_t y = 0; y < height; ++y)
      for (std::uint32_t x = 0; x < width; ++x) {
        std::uint8_t* p = b.mem.data() + y * stride() + x * bpp;
        if (fourcc == V4L2_PIX_FMT_YUYV)
          p[0] = value, p[1] = 128;
        else if (fourcc == V4L2_PIX_FMT_UYVY)
          p[0] = 128, p[1] = value;
        else
          p[0] = value;
      }
    driver_seq += seq_step;
    done.push_back({idx, flags, bytesused ? bytesused : sizeimage(), driver_seq});
    return true;
  }

  // --- observation ---
  mutable std::mutex mu;
  std::vector<std::string> calls;  // ioctl names and syscalls in order
  std::deque<unsigned> queued;     // buffers owned by the driver, waiting to be filled
  bool streaming = false;
  int open_fds = 0;
  int mapped = 0;
  std::uint32_t fourcc = 0;
  std::uint32_t requested_count = 0;

  int count(const std::string& call) const {
    std::lock_guard lk(mu);
    return static_cast<int>(std::count(calls.begin(), calls.end(), call));
  }
  std::size_t queued_count() const {
    std::lock_guard lk(mu);
    return queued.size();
  }

  // --- V4l2Io ---
  int open(const char*, int) override {
    std::lock_guard lk(mu);
    calls.push_back("open");
    if (!present) return fail(ENOENT);
    ++open_fds;
    return 42;
  }
  int close(int) override {
    std::lock_guard lk(mu);
    calls.push_back("close");
    --open_fds;
    streaming = false;
    queued.clear();
    done.clear();
    return 0;
  }
  void* mmap(std::size_t length, int, int, int, off_t offset) override {
    std::lock_guard lk(mu);
    calls.push_back("mmap");
    const auto idx = static_cast<std::size_t>(offset / kOffsetStep);
    if (idx >= bufs.size() || length != bufs[idx].mem.size()) {
      errno = EINVAL;
      return MAP_FAILED;
    }
    ++mapped;
    return bufs[idx].mem.data();
  }
  int munmap(void*, std::size_t) override {
    std::lock_guard lk(mu);
    calls.push_back("munmap");
    --mapped;
    return 0;
  }
  int poll(pollfd* fds, nfds_t, int) override {
    std::unique_lock lk(mu);
    calls.push_back("poll");
    if (poll_eintr > 0) {
      --poll_eintr;
      return fail(EINTR);
    }
    if (unplugged) {
      fds[0].revents = POLLERR;
      return 1;
    }
    // No timer here: an empty queue is "the timeout passed" at once, which
    // keeps the tests fast; the source must then report a timeout.
    fds[0].revents = done.empty() && dqbuf_eagain == 0 ? 0 : POLLIN;
    return fds[0].revents ? 1 : 0;
  }
  int ioctl(int, unsigned long req, void* arg) override {
    std::lock_guard lk(mu);
    switch (req) {
      case VIDIOC_QUERYCAP: {
        calls.push_back("QUERYCAP");
        auto* c = static_cast<v4l2_capability*>(arg);
        std::memset(c, 0, sizeof *c);
        c->capabilities = V4L2_CAP_DEVICE_CAPS | V4L2_CAP_STREAMING | (capture_cap ? V4L2_CAP_VIDEO_CAPTURE : 0);
        c->device_caps = c->capabilities & ~V4L2_CAP_DEVICE_CAPS;
        return 0;
      }
      case VIDIOC_ENUM_FMT: {
        calls.push_back("ENUM_FMT");
        auto* d = static_cast<v4l2_fmtdesc*>(arg);
        if (d->index >= formats.size()) return fail(EINVAL);
        d->pixelformat = formats[d->index];
        return 0;
      }
      case VIDIOC_G_FMT: {
        calls.push_back("G_FMT");
        fill_fmt(static_cast<v4l2_format*>(arg));
        return 0;
      }
      case VIDIOC_S_FMT: {
        calls.push_back("S_FMT");
        auto* f = static_cast<v4l2_format*>(arg);
        if (std::find(formats.begin(), formats.end(), f->fmt.pix.pixelformat) != formats.end())
          fourcc = f->fmt.pix.pixelformat;
        else if (!fourcc)
          fourcc = formats.front();
        if (!fixed_size) {
          width = f->fmt.pix.width;
          height = f->fmt.pix.height;
        }
        fill_fmt(f);
        return 0;
      }
      case VIDIOC_G_PARM: {
        calls.push_back("G_PARM");
        auto* p = static_cast<v4l2_streamparm*>(arg);
        p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
        return 0;
      }
      case VIDIOC_S_PARM: {
        calls.push_back("S_PARM");
        const auto* p = static_cast<v4l2_streamparm*>(arg);
        fps_num = p->parm.capture.timeperframe.numerator;
        fps_den = p->parm.capture.timeperframe.denominator;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        calls.push_back("REQBUFS");
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        if (streaming) return fail(EBUSY);
        if (r->count && mapped) return fail(EBUSY);
        requested_count = r->count;
        r->count = std::min(r->count, max_buffers);
        bufs.assign(r->count, Buf{});
        for (auto& b : bufs) b.mem.assign(sizeimage(), 0);
        queued.clear();
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        calls.push_back("QUERYBUF");
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= bufs.size()) return fail(EINVAL);
        b->length = static_cast<std::uint32_t>(bufs[b->index].mem.size());
        b->m.offset = b->index * kOffsetStep;
        return 0;
      }
      case VIDIOC_QBUF: {
        calls.push_back("QBUF");
        const auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= bufs.size()) return fail(EINVAL);
        if (std::find(queued.begin(), queued.end(), b->index) != queued.end()) return fail(EINVAL);
        queued.push_back(b->index);
        return 0;
      }
      case VIDIOC_DQBUF: {
        calls.push_back("DQBUF");
        if (dqbuf_eintr > 0) {
          --dqbuf_eintr;
          return fail(EINTR);
        }
        if (unplugged) return fail(ENODEV);
        if (dqbuf_eagain > 0) {
          --dqbuf_eagain;
          return fail(EAGAIN);
        }
        if (done.empty()) return fail(EAGAIN);
        const Done d = done.front();
        done.pop_front();
        auto* b = static_cast<v4l2_buffer*>(arg);
        b->index = d.index;
        b->flags = d.flags | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
        b->bytesused = d.bytesused;
        b->sequence = d.seq;
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        b->timestamp.tv_sec = ts.tv_sec;
        b->timestamp.tv_usec = ts.tv_nsec / 1000;
        return 0;
      }
      case VIDIOC_STREAMON:
        calls.push_back("STREAMON");
        streaming = true;
        return 0;
      case VIDIOC_STREAMOFF:
        calls.push_back("STREAMOFF");
        streaming = false;
        queued.clear();  // STREAMOFF takes every buffer back from the driver
        done.clear();
        return 0;
      default: calls.push_back("ioctl?"); return fail(ENOTTY);
    }
  }

  std::uint32_t fps_num = 0, fps_den = 0;

 private:
  static constexpr off_t kOffsetStep = 1 << 20;
  struct Buf {
    std::vector<std::uint8_t> mem;
  };
  struct Done {
    unsigned index;
    std::uint32_t flags, bytesused, seq;
  };
  std::vector<Buf> bufs;
  std::deque<Done> done;
  std::uint32_t driver_seq = 0;

  static int fail(int e) {
    errno = e;
    return -1;
  }
  std::uint32_t bytes_per_pixel() const { return fourcc == V4L2_PIX_FMT_YUYV || fourcc == V4L2_PIX_FMT_UYVY ? 2 : 1; }
  std::uint32_t stride() const { return width * bytes_per_pixel() + stride_pad; }
  std::uint32_t sizeimage() const {
    const bool planar420 = fourcc == V4L2_PIX_FMT_NV12 || fourcc == V4L2_PIX_FMT_NV21 ||
                           fourcc == V4L2_PIX_FMT_YUV420 || fourcc == V4L2_PIX_FMT_YVU420;
    return stride() * height * (planar420 ? 3 : 2) / 2;  // 420: 1.5 x; others: x 1 (2/2)
  }
  void fill_fmt(v4l2_format* f) const {
    f->fmt.pix.pixelformat = fourcc ? fourcc : formats.front();
    f->fmt.pix.width = width;
    f->fmt.pix.height = height;
    f->fmt.pix.bytesperline = stride();
    f->fmt.pix.sizeimage = sizeimage();
    f->fmt.pix.field = V4L2_FIELD_NONE;
  }
};

}  // namespace sphered::capture::testing
