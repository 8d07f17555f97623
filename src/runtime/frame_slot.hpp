#pragma once
// The bounded hand-off between the capture thread and the measurement thread:
// one pending frame, latest wins.
//
// Threading: put() is called by the capture thread only, take() by the
// measurement thread only; close(), dropped() and the counters from any thread.
//
// Why one slot and not a queue: the PLC wants the newest result, so a frame
// that waited behind a slower measurement is worth less than the next one.
// When put() replaces a frame nobody took, that frame is dropped (counted)
// and its keepalive released outside the lock, which hands a backend buffer
// straight back to the driver. A frame that take() returned belongs to the
// measurement thread: the slot no longer references it, so nothing the capture
// thread does can overwrite its pixels (backends requeue a buffer only when
// the last Frame copy holding its keepalive dies).
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>

#include "sphered/frame.hpp"

namespace sphered {

class FrameSlot {
 public:
  // Capture thread. Returns false when the slot is closed (the frame is discarded).
  bool put(Frame frame) {
    std::optional<Frame> replaced;
    {
      std::lock_guard lk(mu_);
      if (closed_) return false;
      if (pending_) {
        replaced = std::move(pending_);
        ++dropped_;
      }
      pending_ = std::move(frame);
      ++put_;
    }
    cv_.notify_one();
    return true;  // `replaced` (if any) dies here, after the lock is released
  }

  // Measurement thread. Waits up to `timeout` for a frame; nullopt on timeout
  // or once the slot is closed and empty.
  std::optional<Frame> take(std::chrono::milliseconds timeout) {
    std::unique_lock lk(mu_);
    cv_.wait_for(lk, timeout, [&] { return pending_.has_value() || closed_; });
    if (!pending_) return std::nullopt;
    std::optional<Frame> f = std::move(pending_);
    pending_.reset();
    ++taken_;
    return f;
  }

  // Any thread: wakes take(); later put()s are refused. The pending frame is
  // released so its backend buffer can be returned before the source stops.
  void close() {
    std::optional<Frame> released;
    {
      std::lock_guard lk(mu_);
      closed_ = true;
      released = std::move(pending_);
      pending_.reset();
    }
    cv_.notify_all();
  }

  std::uint64_t dropped() const {
    std::lock_guard lk(mu_);
    return dropped_;
  }
  // dropped(), or nullopt while another thread holds the slot's lock. Lets a
  // test prove that a keepalive is released outside the lock (without a
  // deadlock to detect): call it from a second thread inside the release hook.
  std::optional<std::uint64_t> dropped_if_unlocked() const {
    std::unique_lock lk(mu_, std::try_to_lock);
    if (!lk.owns_lock()) return std::nullopt;
    return dropped_;
  }
  std::uint64_t put_count() const {
    std::lock_guard lk(mu_);
    return put_;
  }
  std::uint64_t taken() const {
    std::lock_guard lk(mu_);
    return taken_;
  }

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::optional<Frame> pending_;
  bool closed_ = false;
  std::uint64_t dropped_ = 0, put_ = 0, taken_ = 0;
};

}  // namespace sphered
