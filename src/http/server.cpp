#include "http/server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>

#include <httplib.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "annotate/annotate.hpp"
#include "http/metrics.hpp"
#include "io/image_encode.hpp"
#include "http/page.hpp"
#include "sphered/error.hpp"
#include "sphered/version.hpp"

namespace sphered {

namespace {

// The HTTP threads yield to capture and measurement when the machine is busy.
constexpr int kHttpNice = 10;

void lower_this_thread_priority() {
  // On Linux the nice value is per thread (setpriority with the thread id).
  (void)setpriority(PRIO_PROCESS, static_cast<id_t>(::syscall(SYS_gettid)), kHttpNice);
}

// cpp-httplib's TaskQueue with a fixed number of workers (http.threads) that
// run at lower priority. Accepted connections wait in the queue while every
// worker is busy; after stop() the library hands queued connections an
// invalid listening socket, so they are closed at once.
class NicePool : public httplib::TaskQueue {
 public:
  explicit NicePool(int n) {
    for (int i = 0; i < n; ++i)
      threads_.emplace_back([this] {
        lower_this_thread_priority();
        for (;;) {
          std::function<void()> fn;
          {
            std::unique_lock lk(mu_);
            cv_.wait(lk, [&] { return stop_ || !jobs_.empty(); });
            if (jobs_.empty()) return;
            fn = std::move(jobs_.front());
            jobs_.pop_front();
          }
          fn();
        }
      });
  }
  ~NicePool() override { shutdown(); }
  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lk(mu_);
      jobs_.push_back(std::move(fn));
    }
    cv_.notify_one();
  }
  void shutdown() override {
    {
      std::lock_guard lk(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_)
      if (t.joinable()) t.join();
  }

 private:
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> jobs_;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

bool peer_allowed(const std::vector<IpNetwork>& allow, const std::string& addr) {
  if (allow.empty()) return true;
  sockaddr_in a4{};
  sockaddr_in6 a6{};
  if (inet_pton(AF_INET, addr.c_str(), &a4.sin_addr) == 1) {
    a4.sin_family = AF_INET;
    return network_list_allows(allow, reinterpret_cast<const sockaddr*>(&a4));
  }
  if (inet_pton(AF_INET6, addr.c_str(), &a6.sin6_addr) == 1) {
    a6.sin6_family = AF_INET6;
    return network_list_allows(allow, reinterpret_cast<const sockaddr*>(&a6));
  }
  return false;  // an address we cannot read is not on any list
}

double or_null_nan(double v) { return v; }

nlohmann::json number_or_null(std::optional<double> v) {
  if (!v || !std::isfinite(*v)) return nullptr;
  return *v;
}

}  // namespace

struct HttpServer::Impl {
  HttpConfig cfg;
  ResultStore& results;
  const StatusBoard& status;
  HttpSources sources;
  // Shared with the ResultStore's listener, which may outlive the server.
  std::shared_ptr<ResultMetrics> metrics = std::make_shared<ResultMetrics>();
  httplib::Server svr;
  std::thread listener;
  std::atomic<bool> started{false}, stopped{false};
  std::atomic<std::uint64_t> requests{0}, refused{0}, encoded{0};

  // The JPEG cache: one per flavour (raw, annotated); one encoder at a time.
  struct Jpeg {
    std::uint64_t seq = 0;
    std::int64_t made_ns = 0;
    std::shared_ptr<const std::string> bytes;
  };
  std::mutex jpeg_mu;
  Jpeg jpeg[2];

  Impl(const HttpConfig& c, ResultStore& r, const StatusBoard& s, HttpSources src)
      : cfg(c), results(r), status(s), sources(std::move(src)) {}

  std::shared_ptr<const std::string> frame_jpeg(bool annotated, std::string* why) {
    std::lock_guard lk(jpeg_mu);
    Jpeg& j = jpeg[annotated ? 1 : 0];
    const auto latest = results.latest();
    const std::int64_t now = now_monotonic_ns();
    const auto min_gap = static_cast<std::int64_t>(1e9 / cfg.frame_rate_hz);
    if (j.bytes && (!latest || latest->result_seq == j.seq || now - j.made_ns < min_gap)) return j.bytes;
    if (!latest) {
      *why = "no result published yet";
      return nullptr;
    }
    if (!latest->frame || latest->frame->image.empty()) {
      // Errors without pixels (a corrupt frame) still get a picture with the status line.
      if (!annotated) {
        *why =
            "the latest result has no image (frame " + std::string(to_string(latest->measurement.frame.status)) + ")";
        return j.bytes;
      }
    }
    cv::Mat img;
    const cv::Mat none;
    const cv::Mat& gray = latest->frame ? latest->frame->image : none;
    if (annotated) {
      AnnotateOptions o;
      o.width = cfg.frame_width;
      img = annotate_frame(gray, latest->measurement, sources.camera_model, o);
    } else {
      const double s = static_cast<double>(cfg.frame_width) / gray.cols;
      cv::resize(gray, img, cv::Size(cfg.frame_width, std::max(1, cvRound(gray.rows * s))), 0, 0, cv::INTER_AREA);
    }
    std::vector<std::uint8_t> buf;
    std::string err;
    if (!encode_jpeg(img, buf, cfg.jpeg_quality, &err)) {
      *why = "JPEG encoding failed: " + err;
      return j.bytes;
    }
    encoded.fetch_add(1);
    j.seq = latest->result_seq;
    j.made_ns = now;
    j.bytes = std::make_shared<const std::string>(buf.begin(), buf.end());
    return j.bytes;
  }

  MetricsInput metrics_input() {
    MetricsInput in;
    in.status = status.snapshot();
    if (sources.camera) in.camera_errors_by_kind = sources.camera().errors_by_kind;
    if (sources.modbus) {
      const HttpModbusInfo m = sources.modbus();
      in.modbus_enabled = m.enabled;
      in.modbus_clients = m.clients_now;
      in.modbus_connections_refused = m.connections_refused;
      in.modbus_requests_by_fc = m.requests_by_fc;
      in.modbus_exceptions_by_fc = m.exceptions_by_fc;
    }
    in.latest = results.latest();
    in.http_requests = requests.load();
    in.http_refused = refused.load();
    in.frames_encoded = encoded.load();
    return in;
  }

  std::string status_json() {
    using nlohmann::json;
    const StatusSnapshot s = status.snapshot();
    const auto latest = results.latest();
    json j;
    j["schema"] = 1;
    j["version"] = kVersion;
    j["time_unix_ms"] = now_realtime_ns() / 1'000'000;
    if (latest) {
      const Measurement& m = latest->measurement;
      json r;
      r["seq"] = latest->result_seq;
      r["frame"] = {{"sequence", m.frame.sequence},
                    {"source_frame_id", m.frame.source_frame_id},
                    {"name", m.frame.name},
                    {"status", to_string(m.frame.status)}};
      r["status"] = to_string(m.status);
      r["error"] = m.error;
      r["status_line"] = frame_status_line(m);
      r["processing_ms"] = m.total_ms;
      r["latency_ms"] = static_cast<double>(latest->latency_us) / 1000.0;
      r["published_unix_ms"] = latest->published_realtime_ns / 1'000'000;
      r["trigger_tag"] = m.trigger_tag;
      json sp = json::array();
      for (const auto& p : m.spheres) {
        json o;
        o["id"] = p.id;
        o["valid"] = p.valid;
        o["reason"] = p.reason;
        if (p.valid) {
          o["x_mm"] = p.position_mm[0];
          o["y_mm"] = p.position_mm[1];
          o["z_mm"] = p.position_mm[2];
        } else {
          o["x_mm"] = o["y_mm"] = o["z_mm"] = nullptr;
        }
        o["sigma_mm"] = number_or_null(sphere_sigma_mm(p));
        o["center_px"] = {p.center_px.x, p.center_px.y};
        o["edge_points"] = p.edge_points;
        o["fit_rms_px"] = or_null_nan(p.fit_rms_px);
        sp.push_back(o);
      }
      r["spheres"] = sp;
      json d = json::array();
      for (const auto& x : m.distances) d.push_back({{"a", x.a}, {"b", x.b}, {"d_mm", x.d_mm}});
      r["distances"] = d;
      j["result"] = r;
    } else {
      j["result"] = nullptr;
    }
    j["counters"] = {{"frames_received", s.frames_received},
                     {"frames_measured", s.frames_measured},
                     {"frames_dropped", s.frames_dropped},
                     {"frames_incomplete", s.frames_incomplete},
                     {"frames_corrupt", s.frames_corrupt},
                     {"camera_errors", s.camera_errors},
                     {"reconnects", s.reconnects}};
    j["processing_ms"] = {{"last", s.processing_ms_last}, {"mean", s.processing_ms_mean}, {"max", s.processing_ms_max}};
    j["latency_ms"] = {{"last", s.latency_ms_last}, {"max", s.latency_ms_max}};
    j["fps"] = s.fps;
    j["error"] = {{"code", to_string(s.error)}, {"number", static_cast<int>(s.error)}, {"text", s.last_error_text}};
    {
      HttpCameraInfo c;
      if (sources.camera) c = sources.camera();
      j["camera"] = {{"ok", s.camera_ok},
                     {"description", c.description},
                     {"last_error", c.last_error},
                     {"errors_by_kind", c.errors_by_kind}};
    }
    {
      HttpModbusInfo m;
      if (sources.modbus) m = sources.modbus();
      j["modbus"] = {{"enabled", m.enabled},
                     {"listen", m.listen},
                     {"port", m.port},
                     {"clients_now", m.clients_now},
                     {"connections_accepted", m.connections_accepted},
                     {"connections_refused", m.connections_refused},
                     {"requests", m.requests},
                     {"exceptions", m.exceptions},
                     {"last_request_unix_ms",
                      m.last_request_realtime_ns ? json(m.last_request_realtime_ns / 1'000'000) : json(nullptr)}};
      // The counters of /metrics, keyed as its labels are: {"0x04": n}, {"0x06": {"0x02": n}}.
      json by_fc = json::object(), ex_by_fc = json::object();
      for (const auto& [fc, n] : m.requests_by_fc) by_fc[modbus_code(fc)] = n;
      for (const auto& [key, n] : m.exceptions_by_fc) ex_by_fc[modbus_code(key.first)][modbus_code(key.second)] = n;
      j["modbus"]["requests_by_function"] = by_fc;
      j["modbus"]["exceptions_by_function"] = ex_by_fc;
    }
    json errs = json::array();
    for (const auto& e : metrics->last_errors())
      errs.push_back({{"unix_ms", e.realtime_ns / 1'000'000}, {"frame", e.frame}, {"text", e.text}});
    j["last_errors"] = errs;
    json c = json::object();
    for (const auto& [k, v] : sources.config_summary) c[k] = v;
    j["config"] = c;
    j["http"] = {{"requests", requests.load()}, {"refused", refused.load()}, {"frames_encoded", encoded.load()}};
    // Invalid UTF-8 in a reason or a file name must not turn the page into a 500.
    return j.dump(-1, ' ', false, json::error_handler_t::replace);
  }
};

HttpServer::HttpServer(const HttpConfig& config, ResultStore& results, const StatusBoard& status, HttpSources sources)
    : impl_(std::make_unique<Impl>(config, results, status, std::move(sources))) {
  results.add_listener([m = impl_->metrics](const std::shared_ptr<const PublishedResult>& r) { m->on_result(*r); });
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::start() {
  Impl& im = *impl_;
  auto& svr = im.svr;
  const int threads = im.cfg.threads;
  svr.new_task_queue = [threads] { return new NicePool(threads); };
  const auto t = std::chrono::milliseconds(im.cfg.timeout_ms);
  svr.set_read_timeout(t);
  svr.set_write_timeout(t);
  svr.set_keep_alive_timeout(std::max<time_t>(1, im.cfg.timeout_ms / 1000));
  svr.set_keep_alive_max_count(100);
  svr.set_payload_max_length(0);  // GET only: no request body is ever read
  // cpp-httplib writes the headers and the body of a response separately; with
  // Nagle's algorithm the body then waits for the client's delayed ACK, ~40 ms
  // for every /status.json and /metrics on a keep-alive connection (what a
  // browser polling the page has; tools/sphered-fake-camera/poll_http.py).
  svr.set_tcp_nodelay(true);
  svr.set_pre_routing_handler([&im](const httplib::Request& req, httplib::Response& res) {
    im.requests.fetch_add(1);
    if (!peer_allowed(im.cfg.allow, req.remote_addr)) {
      im.refused.fetch_add(1);
      res.status = 403;
      res.set_content("403 forbidden: this address is not in http.allow\n", "text/plain");
      return httplib::Server::HandlerResponse::Handled;
    }
    if (req.method != "GET" && req.method != "HEAD") {
      res.status = 405;
      res.set_header("Allow", "GET, HEAD");
      res.set_content("405 method not allowed: the status page is read-only\n", "text/plain");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  svr.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(http_page::kIndexHtml, "text/html; charset=utf-8");
  });
  svr.Get("/status.json", [&im](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(im.status_json(), "application/json");
  });
  svr.Get("/metrics", [&im](const httplib::Request&, httplib::Response& res) {
    res.set_content(render_metrics(im.metrics_input(), *im.metrics), "text/plain; version=0.0.4; charset=utf-8");
  });
  svr.Get("/frame.jpg", [&im](const httplib::Request& req, httplib::Response& res) {
    const std::string a = req.has_param("annotated") ? req.get_param_value("annotated") : "1";
    if (a != "0" && a != "1") {
      res.status = 400;
      res.set_content("400: annotated must be 0 or 1\n", "text/plain");
      return;
    }
    std::string why;
    const auto jpeg = im.frame_jpeg(a == "1", &why);
    res.set_header("Cache-Control", "no-store");
    if (!jpeg) {
      res.status = 503;
      res.set_content("503: " + why + "\n", "text/plain");
      return;
    }
    // The shared bytes stay alive for the response: copy once into the body.
    res.set_content(*jpeg, "image/jpeg");
  });
  svr.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) res.set_content(std::to_string(res.status) + "\n", "text/plain");
  });
  svr.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "unknown";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {}
    spdlog::error("http: handler threw (a bug): {}", what);
    res.status = 500;
    res.set_content("500 internal error\n", "text/plain");
  });

  int port = 0;
  if (im.cfg.port == 0)
    port = svr.bind_to_any_port(im.cfg.listen);
  else if (svr.bind_to_port(im.cfg.listen, im.cfg.port))
    port = im.cfg.port;
  if (port <= 0)
    throw StartupError("http: cannot listen on " + im.cfg.listen + ":" + std::to_string(im.cfg.port) + ": " +
                       std::strerror(errno));
  port_ = static_cast<std::uint16_t>(port);
  im.started = true;
  im.listener = std::thread([&im] {
    lower_this_thread_priority();
    if (!im.svr.listen_after_bind() && !im.stopped) spdlog::error("http: the accept loop ended unexpectedly");
  });
}

void HttpServer::stop() {
  Impl& im = *impl_;
  if (im.stopped.exchange(true)) return;
  if (!im.started) return;
  im.svr.stop();
  if (im.listener.joinable()) im.listener.join();
}

HttpServerStats HttpServer::stats() const {
  return {impl_->requests.load(), impl_->refused.load(), impl_->encoded.load()};
}

}  // namespace sphered
