#include "app/status_page.hpp"

#include <spdlog/spdlog.h>

#include "modbus/server.hpp"
#include "runtime/runtime.hpp"

namespace sphered {

std::unique_ptr<HttpServer> start_status_page(const Config& cfg, ResultStore& results, const StatusBoard& status,
                                              const Runtime& runtime, const ModbusServer* modbus) {
  HttpSources src;
  src.camera_model = &cfg.calibration;
  // FrameSource::stats() and describe() may be called from any thread.
  src.camera = [&runtime] {
    HttpCameraInfo c;
    const FrameSource& s = runtime.source();
    c.description = s.describe();
    const SourceStats st = s.stats();
    c.last_error = st.last_error;
    c.errors_by_kind = {st.errors.begin(), st.errors.end()};
    return c;
  };
  const ModbusConfig mc = cfg.modbus;
  src.modbus = [modbus, mc] {
    HttpModbusInfo m;
    m.enabled = modbus != nullptr;
    m.listen = mc.listen;
    m.port = modbus ? modbus->port() : mc.port;
    if (modbus) {
      const ModbusServerStats s = modbus->stats();  // any thread
      m.clients_now = s.clients_now;
      m.connections_accepted = s.connections_accepted;
      m.connections_refused = s.connections_refused;
      m.requests = s.requests;
      m.exceptions = s.exceptions;
      m.last_request_realtime_ns = s.last_request_realtime_ns;
      for (const auto& [fc, n] : s.requests_by_function) m.requests_by_fc[fc] = n;
      for (const auto& [key, n] : s.exceptions_by_function) m.exceptions_by_fc[{key.first, key.second}] = n;
    }
    return m;
  };
  auto& c = src.config_summary;
  c.emplace_back("config file", cfg.source_path.empty() ? "(built in)" : cfg.source_path);
  c.emplace_back("camera.backend", std::string(enum_name(kBackendNames, cfg.camera.backend)));
  c.emplace_back("calibration image size", cfg.calibration.image_size
                                               ? std::to_string(cfg.calibration.image_size->width) + "x" +
                                                     std::to_string(cfg.calibration.image_size->height)
                                               : "any");
  c.emplace_back("sphere.radius_mm", fmt::format("{}", cfg.pipeline.radius_mm));
  c.emplace_back("sphere.expected_count", std::to_string(cfg.pipeline.expected_spheres));
  c.emplace_back("modbus", cfg.modbus.enabled ? fmt::format("{}:{}", cfg.modbus.listen, cfg.modbus.port) : "disabled");
  c.emplace_back("http", fmt::format("{}:{} ({} threads, {} JPEG/s max)", cfg.http.listen, cfg.http.port,
                                     cfg.http.threads, cfg.http.frame_rate_hz));
  std::string allow;
  for (const auto& n : cfg.http.allow) allow += (allow.empty() ? "" : ", ") + n.text;
  c.emplace_back("http.allow", allow.empty() ? "everyone who can connect" : allow);
  c.emplace_back("output.jsonl", cfg.output.jsonl.empty() ? "off" : cfg.output.jsonl);
  c.emplace_back("output.save_frames", cfg.output.save_frames.enabled ? cfg.output.save_frames.dir : "off");

  auto server = std::make_unique<HttpServer>(cfg.http, results, status, std::move(src));
  server->start();
  spdlog::info("http: status page on http://{}:{}/", cfg.http.listen, server->port());
  return server;
}

}  // namespace sphered
