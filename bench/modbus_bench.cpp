// Modbus load tool: N concurrent libmodbus clients hammer full-block FC04
// reads (registers 0..121) and the tool prints reads per second and the reply
// latency distribution. It prints figures; it never passes or fails.
//
//   modbus_bench [--clients 8] [--seconds 5] [--fps 25] [--connect HOST:PORT]
//
// Without --connect it starts a ModbusServer in-process (default config,
// loopback, ephemeral port) and publishes synthetic results at --fps, like a
// pipeline at camera rate. With --connect it loads a running sphered (e.g. the
// sim backend at 25 fps) and only reads.
#include <modbus/modbus.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "modbus/register_image.hpp"
#include "modbus/server.hpp"

using namespace sphered;
using Clock = std::chrono::steady_clock;

namespace {

struct ClientResult {
  std::vector<double> latency_us;
  std::uint64_t errors = 0, mixed = 0;
};

Measurement fake_measurement(std::uint64_t k) {
  Measurement m;
  m.frame.source_frame_id = k;
  m.frame.t_realtime_ns = now_realtime_ns();
  m.status = MeasureStatus::ok;
  for (int i = 0; i < 3; ++i) {
    SphereResult s;
    s.id = i;
    s.valid = true;
    s.position_mm = cv::Vec3d(-60.0 + 60 * i, 5.0 * std::sin(static_cast<double>(k) * 0.1), 600.0);
    s.fit_rms_px = 0.02;
    m.spheres.push_back(s);
  }
  return m;
}

void client_loop(const std::string& host, int port, Clock::time_point end, ClientResult& out) {
  modbus_t* ctx = modbus_new_tcp(host.c_str(), port);
  modbus_set_response_timeout(ctx, 1, 0);
  if (modbus_connect(ctx) != 0) {
    ++out.errors;
    modbus_free(ctx);
    return;
  }
  std::uint16_t regs[modbus::kBlockSize];
  out.latency_us.reserve(200000);
  while (Clock::now() < end) {
    const auto t0 = Clock::now();
    const int n = modbus_read_input_registers(ctx, 0, modbus::kBlockSize, regs);
    const auto t1 = Clock::now();
    if (n != modbus::kBlockSize) {
      ++out.errors;
      continue;
    }
    if (modbus::get_u32(&regs[modbus::ir::seq_begin]) != modbus::get_u32(&regs[modbus::ir::seq_end])) ++out.mixed;
    out.latency_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  modbus_close(ctx);
  modbus_free(ctx);
}

double percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  const auto k = static_cast<std::size_t>(
      std::clamp(p * static_cast<double>(v.size() - 1), 0.0, static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

int main(int argc, char** argv) {
  int clients = 8;
  double seconds = 5, fps = 25;
  std::string connect;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    if (a == "--clients" && v)
      clients = std::max(1, std::atoi(argv[++i]));
    else if (a == "--seconds" && v)
      seconds = std::max(0.5, std::atof(argv[++i]));
    else if (a == "--fps" && v)
      fps = std::max(0.0, std::atof(argv[++i]));
    else if (a == "--connect" && v)
      connect = argv[++i];
    else {
      std::fprintf(stderr, "usage: %s [--clients N] [--seconds S] [--fps F] [--connect HOST:PORT]\n", argv[0]);
      return 2;
    }
  }
  spdlog::set_level(spdlog::level::warn);

  ResultStore store;
  StatusBoard board;
  MeasurementControl control;
  std::unique_ptr<ModbusServer> server;
  std::thread publisher;
  std::atomic<bool> stop{false};
  std::string host = "127.0.0.1";
  int port = 0;
  ModbusConfig cfg;
  if (connect.empty()) {
    cfg.port = 0;
    cfg.max_clients = std::max(cfg.max_clients, clients);
    board.running = board.camera_ok = true;
    server = std::make_unique<ModbusServer>(cfg, store, board, control);
    server->start();
    port = server->port();
    if (fps > 0)
      publisher = std::thread([&] {
        std::uint64_t k = 0;
        const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / fps));
        auto next = Clock::now();
        while (!stop) {
          if (control.on_frame().measure) store.publish(fake_measurement(++k));
          next += period;
          std::this_thread::sleep_until(next);
        }
      });
  } else {
    const auto colon = connect.rfind(':');
    if (colon == std::string::npos) {
      std::fprintf(stderr, "--connect wants HOST:PORT\n");
      return 2;
    }
    host = connect.substr(0, colon);
    port = std::atoi(connect.c_str() + colon + 1);
  }

  std::vector<ClientResult> results(static_cast<std::size_t>(clients));
  std::vector<std::thread> threads;
  const auto start = Clock::now();
  const auto end = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  for (int c = 0; c < clients; ++c)
    threads.emplace_back(client_loop, host, port, end, std::ref(results[static_cast<std::size_t>(c)]));
  for (auto& t : threads) t.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  stop = true;
  if (publisher.joinable()) publisher.join();

  std::vector<double> all;
  std::uint64_t errors = 0, mixed = 0;
  for (auto& r : results) {
    all.insert(all.end(), r.latency_us.begin(), r.latency_us.end());
    errors += r.errors;
    mixed += r.mixed;
  }
  std::printf("modbus_bench: %s, %d clients, %.1f s, full-block FC04 reads (122 registers)%s\n",
              connect.empty() ? "in-process server" : ("sphered at " + connect).c_str(), clients, elapsed,
              connect.empty() ? (", synthetic results at " + std::to_string(static_cast<int>(fps)) +
                                 " fps, max_requests_per_s " + std::to_string(cfg.max_requests_per_s) + " per client")
                                    .c_str()
                              : "");
  std::printf("  reads: %zu total, %.0f reads/s total, %.0f reads/s per client\n", all.size(),
              static_cast<double>(all.size()) / elapsed, static_cast<double>(all.size()) / elapsed / clients);
  std::printf("  reply latency: p50 %.3f ms, p99 %.3f ms, p99.9 %.3f ms, max %.3f ms\n", percentile(all, 0.50) / 1000,
              percentile(all, 0.99) / 1000, percentile(all, 0.999) / 1000,
              all.empty() ? 0.0 : *std::max_element(all.begin(), all.end()) / 1000);
  std::printf("  errors: %llu, mixed blocks (seq begin != seq end): %llu\n", static_cast<unsigned long long>(errors),
              static_cast<unsigned long long>(mixed));
  if (server) server->stop();
  return 0;
}
