#pragma once
// The thin seam between the V4L2 streaming loop and the kernel: every system
// call the loop makes goes through V4l2Io, so the loop's logic (format
// negotiation, EINTR/EAGAIN, timeouts, buffer requeueing, STREAMOFF/munmap)
// is unit-tested against a scripted fake (tests/capture/fake_v4l2.hpp).
// Semantics are exactly the system calls': -1 (or MAP_FAILED) and errno.
//
// Threading: calls for one fd may come from the capture thread (DQBUF, poll)
// and, when a frame's last copy dies, from the measurement thread (QBUF); the
// source serialises its ioctls with a mutex, poll() is never under it.
#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <memory>

namespace sphered::capture {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(std::size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  virtual int poll(pollfd* fds, nfds_t nfds, int timeout_ms) = 0;
};

// The real kernel.
std::shared_ptr<V4l2Io> system_v4l2_io();

}  // namespace sphered::capture
