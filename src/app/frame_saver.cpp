#include "app/frame_saver.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <vector>

#include <spdlog/spdlog.h>

#include "io/image_encode.hpp"
#include "io/jsonl.hpp"
#include "sphered/error.hpp"

namespace sphered {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kInbox = 2;
constexpr const char* kSetPrefix = "frames-";

struct RingEntry {
  cv::Mat image;     // owned copy
  std::string line;  // the live JSON line
  std::uint64_t sequence = 0;
};

std::string utc_stamp(std::int64_t realtime_ns) {
  const std::time_t t = static_cast<std::time_t>(realtime_ns / 1'000'000'000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[64];
  std::snprintf(b, sizeof b, "%04d%02d%02dT%02d%02d%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>((realtime_ns / 1'000'000) % 1000));
  return b;
}

// Keeps only letters, digits and '-' so a reason can be part of a folder name.
std::string slug(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (std::isalnum(static_cast<unsigned char>(c)))
      o += c;
    else if (!o.empty() && o.back() != '-')
      o += '-';
    if (o.size() >= 40) break;
  }
  while (!o.empty() && o.back() == '-') o.pop_back();
  return o.empty() ? "save" : o;
}

}  // namespace

struct FrameSaver::Shared {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<std::shared_ptr<const PublishedResult>> inbox;
  std::string requested;  // non-empty: a save was requested, with this reason
  bool stop = false;
  FrameSaverStats stats;
};

FrameSaver::FrameSaver(const SaveFramesConfig& config, ResultStore& results)
    : cfg_(config), shared_(std::make_shared<Shared>()) {
  std::error_code ec;
  fs::create_directories(cfg_.dir, ec);
  if (!fs::is_directory(cfg_.dir, ec))
    throw StartupError("output.save_frames.dir: cannot create the folder '" + cfg_.dir + "'");
  results.add_listener([sh = shared_](const std::shared_ptr<const PublishedResult>& r) {
    {
      std::lock_guard lk(sh->mu);
      if (sh->stop) return;
      sh->inbox.push_back(r);
      while (sh->inbox.size() > kInbox) {
        sh->inbox.pop_front();
        ++sh->stats.inbox_dropped;
      }
    }
    sh->cv.notify_one();
  });
}

FrameSaver::~FrameSaver() { stop(); }

void FrameSaver::start() {
  thread_ = std::thread([this] { loop(); });
}

void FrameSaver::stop() {
  {
    std::lock_guard lk(shared_->mu);
    shared_->stop = true;
    shared_->inbox.clear();
  }
  shared_->cv.notify_all();
  if (thread_.joinable()) thread_.join();
}

void FrameSaver::request_save(std::string why) {
  {
    std::lock_guard lk(shared_->mu);
    shared_->requested = why.empty() ? "request" : std::move(why);
  }
  shared_->cv.notify_one();
}

FrameSaverStats FrameSaver::stats() const {
  std::lock_guard lk(shared_->mu);
  return shared_->stats;
}

void FrameSaver::loop() {
  (void)setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), 10);
  Shared& sh = *shared_;
  std::deque<RingEntry> ring;
  std::vector<int> prev_valid;  // ids valid in the previous measured frame
  std::int64_t last_auto_ns = 0;
  bool have_auto = false;

  const auto write_set = [&](const std::string& why, std::int64_t realtime_ns) {
    const fs::path dir = fs::path(cfg_.dir) / (kSetPrefix + utc_stamp(realtime_ns) + "-" + slug(why));
    std::error_code ec;
    fs::create_directories(dir, ec);
    std::ofstream jl(dir / "results.jsonl");
    std::uint64_t written = 0;
    bool ok = static_cast<bool>(jl);
    // Lossless and fast: PNG at compression 1 (a 5 MP frame in ~0.1 s).
    for (std::size_t i = 0; i < ring.size() && ok; ++i) {
      char name[64];
      // Zero-padded index first: the replay lists files in name order = capture order.
      std::snprintf(name, sizeof name, "%04zu-seq%012llu.png", i, static_cast<unsigned long long>(ring[i].sequence));
      ok = write_png_file((dir / name).string(), ring[i].image, 1, nullptr);
      if (ok) {
        jl << ring[i].line << '\n';
        ++written;
      }
    }
    jl.flush();
    ok = ok && static_cast<bool>(jl);
    // The folder stays bounded: the oldest sets go first (names sort by time).
    std::vector<fs::path> sets;
    for (const auto& e : fs::directory_iterator(cfg_.dir, ec))
      if (e.is_directory() && e.path().filename().string().rfind(kSetPrefix, 0) == 0) sets.push_back(e.path());
    std::sort(sets.begin(), sets.end());
    for (std::size_t i = 0; i + static_cast<std::size_t>(cfg_.max_sets) < sets.size(); ++i) fs::remove_all(sets[i], ec);
    std::lock_guard lk(sh.mu);
    sh.stats.frames_written += written;
    if (ok) {
      ++sh.stats.sets_written;
      sh.stats.last_set = dir.string();
      spdlog::info("save_frames: wrote {} frames to {} ({})", written, dir.string(), why);
    } else {
      ++sh.stats.write_errors;
      spdlog::error("save_frames: writing {} failed after {} frames", dir.string(), written);
    }
  };

  for (;;) {
    std::shared_ptr<const PublishedResult> r;
    std::string requested;
    {
      std::unique_lock lk(sh.mu);
      sh.cv.wait(lk, [&] { return sh.stop || !sh.inbox.empty() || !sh.requested.empty(); });
      if (sh.stop) return;
      if (!sh.inbox.empty()) {
        r = std::move(sh.inbox.front());
        sh.inbox.pop_front();
      }
      requested.swap(sh.requested);
    }
    std::string auto_why;
    std::int64_t when = now_realtime_ns();
    if (r) {
      const Measurement& m = r->measurement;
      when = r->published_realtime_ns;
      if (r->frame && !r->frame->image.empty()) {
        ring.push_back({r->frame->image.clone(), to_json_line(m), m.frame.sequence});
        while (ring.size() > static_cast<std::size_t>(cfg_.ring)) ring.pop_front();
      }
      std::vector<int> valid;
      for (const auto& s : m.spheres)
        if (s.valid) valid.push_back(s.id);
      if (cfg_.on_error && m.status == MeasureStatus::error)
        auto_why = "error " + m.error;
      else if (cfg_.on_invalid && m.status == MeasureStatus::ok) {
        for (const auto& s : m.spheres)
          if (!s.valid && std::find(prev_valid.begin(), prev_valid.end(), s.id) != prev_valid.end()) {
            auto_why = "sphere " + std::to_string(s.id) + " invalid " + s.reason;
            break;
          }
        if (auto_why.empty() && valid.size() < prev_valid.size()) auto_why = "fewer valid spheres";
      }
      if (m.status != MeasureStatus::error) prev_valid = std::move(valid);
      r.reset();  // the backend's buffer goes back now
    }
    if (!auto_why.empty()) {
      const std::int64_t now = now_monotonic_ns();
      if (have_auto && static_cast<double>(now - last_auto_ns) < cfg_.min_interval_s * 1e9) {
        std::lock_guard lk(sh.mu);
        ++sh.stats.auto_suppressed;
        auto_why.clear();
      } else {
        have_auto = true;
        last_auto_ns = now;
      }
    }
    if (!requested.empty() && !ring.empty())
      write_set(requested, when);
    else if (!auto_why.empty() && !ring.empty())
      write_set(auto_why, when);
  }
}

}  // namespace sphered
