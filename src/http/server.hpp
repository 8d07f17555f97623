#pragma once
// The read-only status page: `/` (one self-contained page), `/status.json`,
// `/frame.jpg[?annotated=0|1]`, `/metrics` (Prometheus text format). HTTP is
// cpp-httplib's (Debian's libcpp-httplib); this class routes and renders.
//
// It can never slow the measurement:
//  * it only reads: ResultStore::latest() (a shared_ptr to an immutable
//    snapshot, which carries the frame's pixels when the runtime publishes
//    frames) and StatusBoard::snapshot(); the only code it adds to the
//    measurement thread is ResultMetrics::on_result (atomics);
//  * JPEGs are drawn and encoded on the HTTP threads, at most
//    http.frame_rate_hz times a second whatever the number of clients (one
//    encoder at a time; everyone else gets the cached JPEG);
//  * a bounded pool of http.threads workers, run at nice +10 so that on a busy
//    machine the scheduler favours the capture and measurement threads; every
//    read and write has the http.timeout_ms deadline; request line and headers
//    are bounded (8 KiB each, cpp-httplib's limits) and there is no body.
//  * no write endpoint, no file serving: every path but the four is 404, and
//    every method but GET (and HEAD) is refused.
//
// Threading: constructor, start(), stop() and the destructor on the owner
// (the daemon's main) thread; the providers in HttpSources are called on the
// HTTP worker threads and must be thread-safe. The ResultStore, StatusBoard
// and CameraModel must outlive the server.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "http/http_config.hpp"
#include "sphered/camera_model.hpp"
#include "sphered/state/result_store.hpp"
#include "sphered/state/status.hpp"

namespace sphered {

struct HttpCameraInfo {
  std::string description;  // FrameSource::describe()
  std::string last_error;
  std::map<std::string, std::uint64_t> errors_by_kind;  // FrameSource::stats().errors
};

struct HttpModbusInfo {
  bool enabled = false;
  std::string listen;
  int port = 0;
  std::uint32_t clients_now = 0;
  std::uint64_t connections_accepted = 0, connections_refused = 0, requests = 0, exceptions = 0;
  std::int64_t last_request_realtime_ns = 0;  // 0 = no request yet
  // By the request's function code byte; exceptions by (function, exception code). Only codes seen.
  std::map<int, std::uint64_t> requests_by_fc;
  std::map<std::pair<int, int>, std::uint64_t> exceptions_by_fc;
};

// What the app hands the server besides the state: each provider is called on
// an HTTP thread per request (keep them cheap; they must be thread-safe).
struct HttpSources {
  std::function<HttpCameraInfo()> camera;
  std::function<HttpModbusInfo()> modbus;
  std::vector<std::pair<std::string, std::string>> config_summary;  // key -> value, shown as is
  const CameraModel* camera_model = nullptr;                        // maps fits onto the raw frame
};

struct HttpServerStats {
  std::uint64_t requests = 0, refused = 0, frames_encoded = 0;
};

class ResultMetrics;

class HttpServer {
 public:
  HttpServer(const HttpConfig& config, ResultStore& results, const StatusBoard& status, HttpSources sources);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds http.listen:http.port and starts the accept thread and the pool.
  // Throws StartupError when the address cannot be bound. Once per server.
  void start();
  // Stops accepting, ends the connections (each within http.timeout_ms) and
  // joins every thread. Safe to call twice.
  void stop();
  std::uint16_t port() const { return port_.load(); }
  HttpServerStats stats() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  std::atomic<std::uint16_t> port_{0};
};

}  // namespace sphered
