#pragma once
// The hand-off from the measurement thread to its readers (Modbus server,
// JSON writer, sd_notify). Each published result is an immutable snapshot with
// its own sequence number: readers take a shared_ptr and can never see a
// half-updated result.
//
// Threading: publish() is called by the measurement thread only. latest(),
// wait_newer() and listeners may be used from any thread. Listeners run on the
// measurement thread inside publish(): they must be quick and must not block.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "sphered/measurement.hpp"

namespace sphered {

struct PublishedResult {
  std::uint64_t result_seq = 0;  // 1, 2, 3, ... (0 = nothing published yet)
  Measurement measurement;
  std::int64_t published_realtime_ns = 0;
  std::int64_t published_monotonic_ns = 0;
  std::int64_t latency_us = 0;  // frame arrival (t_monotonic) -> published
  // The frame this result was measured on, when the runtime publishes frames
  // (RuntimeOptions::publish_frames: the status page, output.save_frames).
  // The same pixels the measurement read, shared, never copied; readers must
  // treat them as read-only. Holding it keeps the backend's buffer out of its
  // pool, so a reader that keeps a frame for long copies the pixels itself.
  std::shared_ptr<const Frame> frame;
};

class ResultStore {
 public:
  using Listener = std::function<void(const std::shared_ptr<const PublishedResult>&)>;

  std::shared_ptr<const PublishedResult> publish(Measurement m, std::shared_ptr<const Frame> frame = nullptr) {
    auto r = std::make_shared<PublishedResult>();
    r->measurement = std::move(m);
    r->frame = std::move(frame);
    r->published_realtime_ns = now_realtime_ns();
    r->published_monotonic_ns = now_monotonic_ns();
    if (r->measurement.frame.t_monotonic_ns > 0)
      r->latency_us = (r->published_monotonic_ns - r->measurement.frame.t_monotonic_ns) / 1000;
    std::vector<Listener> listeners;
    {
      std::lock_guard lk(mu_);
      r->result_seq = ++seq_;
      latest_ = r;
      listeners = listeners_;
    }
    cv_.notify_all();
    for (auto& l : listeners) l(r);
    return r;
  }

  std::shared_ptr<const PublishedResult> latest() const {
    std::lock_guard lk(mu_);
    return latest_;
  }

  // Blocks until a result with result_seq > seq exists or the timeout passes.
  std::shared_ptr<const PublishedResult> wait_newer(std::uint64_t seq, std::chrono::milliseconds timeout) const {
    std::unique_lock lk(mu_);
    cv_.wait_for(lk, timeout, [&] { return latest_ && latest_->result_seq > seq; });
    return latest_;
  }

  void add_listener(Listener l) {
    std::lock_guard lk(mu_);
    listeners_.push_back(std::move(l));
  }

 private:
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  std::shared_ptr<const PublishedResult> latest_;
  std::uint64_t seq_ = 0;
  std::vector<Listener> listeners_;
};

}  // namespace sphered
