// ModbusServer over real loopback sockets: a libmodbus client (the library a
// PLC-side tool would use), raw sockets for hostile frames, several clients at
// once, and a publisher running far faster than a camera.
#include <gtest/gtest.h>

#include <modbus/modbus.h>

#include <atomic>
#include <map>
#include <thread>
#include <utility>

#include "modbus_test_util.hpp"
#include "sphered/error.hpp"
#include "modbus/mbap.hpp"
#include "modbus/server.hpp"

using namespace sphered;
using namespace sphered::modbus;
using namespace std::chrono_literals;
using sphered::modbus::testing::check_block;
using sphered::modbus::testing::mbap;
using sphered::modbus::testing::RawClient;
using sphered::modbus::testing::read_pdu;
using sphered::modbus::testing::synthetic_measurement;
using Bytes = std::vector<std::uint8_t>;

namespace {

constexpr std::uint16_t bit(int b) { return static_cast<std::uint16_t>(1u << b); }

// A libmodbus TCP client (RAII).
class Client {
 public:
  explicit Client(std::uint16_t port) : ctx_(modbus_new_tcp("127.0.0.1", port)) {
    modbus_set_response_timeout(ctx_, 2, 0);
    ok_ = modbus_connect(ctx_) == 0;
  }
  ~Client() {
    modbus_close(ctx_);
    modbus_free(ctx_);
  }
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;
  bool ok() const { return ok_; }
  modbus_t* ctx() { return ctx_; }
  std::vector<std::uint16_t> input(int addr, int n) {
    std::vector<std::uint16_t> r(static_cast<std::size_t>(n));
    if (modbus_read_input_registers(ctx_, addr, n, r.data()) != n) return {};
    return r;
  }
  std::vector<std::uint16_t> holding(int addr, int n) {
    std::vector<std::uint16_t> r(static_cast<std::size_t>(n));
    if (modbus_read_registers(ctx_, addr, n, r.data()) != n) return {};
    return r;
  }
  bool write(int addr, std::uint16_t v) { return modbus_write_register(ctx_, addr, v) == 1; }
  std::uint16_t status() {
    auto r = input(ir::status, 1);
    return r.empty() ? 0xFFFF : r[0];
  }

 private:
  modbus_t* ctx_;
  bool ok_ = false;
};

class ServerTest : public ::testing::Test {
 protected:
  void start(ModbusConfig cfg = {}) {
    cfg.port = 0;
    cfg.listen = "127.0.0.1";
    board.running = true;
    board.camera_ok = true;
    board.calibration_valid = true;
    server = std::make_unique<ModbusServer>(cfg, store, board, control);
    server->start();
    port = server->port();
    ASSERT_NE(port, 0);
  }
  void TearDown() override {
    stop_publisher = true;
    if (publisher.joinable()) publisher.join();
    if (server) server->stop();
  }
  // Waits until the server shows result `seq` (the hand-off is asynchronous).
  bool wait_seq(Client& c, std::uint32_t seq) {
    for (int i = 0; i < 200; ++i) {
      auto r = c.input(ir::seq_begin, 2);
      if (!r.empty() && get_u32(r.data()) == seq) return true;
      std::this_thread::sleep_for(5ms);
    }
    return false;
  }
  // A stand-in measurement thread: asks MeasurementControl per frame like the
  // runtime does, publishes synthetic results.
  void run_publisher(std::chrono::microseconds period) {
    publisher = std::thread([this, period] {
      std::uint64_t k = 0;
      auto next = std::chrono::steady_clock::now();
      while (!stop_publisher) {
        const auto d = control.on_frame();
        if (d.measure) {
          Measurement m = synthetic_measurement(++k);
          if (d.triggered) m.trigger_tag = d.tag;
          store.publish(std::move(m));
          ++published;
        }
        next += period;
        std::this_thread::sleep_until(next);
      }
    });
  }

  ResultStore store;
  StatusBoard board;
  MeasurementControl control;
  std::unique_ptr<ModbusServer> server;
  std::uint16_t port = 0;
  std::thread publisher;
  std::atomic<bool> stop_publisher{false};
  std::atomic<std::uint64_t> published{0};
};

TEST_F(ServerTest, BindFailureIsAStartupError) {
  start();
  ModbusConfig c;
  c.port = port;
  ModbusServer second(c, store, board, control);
  EXPECT_THROW(second.start(), StartupError);
  c.listen = "not-an-address";
  ModbusServer third(c, store, board, control);
  EXPECT_THROW(third.start(), StartupError);
}

TEST_F(ServerTest, LibmodbusClientReadsTheBlockAndTheMirror) {
  store.publish(synthetic_measurement(5));  // before start: shown at once
  start();
  Client c(port);
  ASSERT_TRUE(c.ok());
  auto block = c.input(0, kBlockSize);
  ASSERT_EQ(block.size(), kBlockSize);
  EXPECT_EQ(get_u32(&block[ir::seq_begin]), 1u);
  EXPECT_EQ(check_block(block.data(), FloatWordOrder::abcd), "");
  EXPECT_EQ(block[ir::n_spheres], 5);
  store.publish(synthetic_measurement(7));
  ASSERT_TRUE(wait_seq(c, 2));
  block = c.input(0, kBlockSize);
  auto mirror = c.holding(kMirrorBase, kBlockSize);
  ASSERT_EQ(mirror.size(), kBlockSize);
  block[ir::status] = mirror[ir::status] = 0;  // heartbeat may tick in between
  block[ir::heartbeat] = mirror[ir::heartbeat] = block[ir::heartbeat + 1] = mirror[ir::heartbeat + 1] = 0;
  EXPECT_EQ(block, mirror);
  EXPECT_FLOAT_EQ(get_f32(&block[ir::spheres + ir::kSphereStride * 6], FloatWordOrder::abcd),
                  static_cast<float>(synthetic_measurement(7).spheres[6].position_mm[0]));

  // Exceptions as libmodbus reports them.
  std::uint16_t r[4];
  EXPECT_EQ(modbus_read_input_registers(c.ctx(), 120, 4, r), 4) << "v1 end and the appended uncertainty block";
  EXPECT_EQ(modbus_read_input_registers(c.ctx(), kInputCount - 2, 4, r), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(c.ctx(), 26, 1), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(c.ctx(), 1001, 1), -1);
  EXPECT_EQ(errno, EMBXILADD);
  EXPECT_EQ(modbus_write_register(c.ctx(), 0, 0x8000), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  std::uint8_t bits[8];
  EXPECT_EQ(modbus_read_bits(c.ctx(), 0, 8, bits), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  std::uint8_t id[64] = {};
  const int n = modbus_report_slave_id(c.ctx(), sizeof id, id);
  ASSERT_GT(n, 2);
  const std::string idstr(reinterpret_cast<char*>(id + 2), static_cast<std::size_t>(n - 2));
  EXPECT_EQ(idstr, "sphered");
  // The connection survives exceptions.
  EXPECT_EQ(c.input(0, 1).size(), 1u);
}

// Per function code counters (read by /metrics): every answered request
// under its function code byte, every exception under (function, exception);
// a framing violation closes the connection and is no request. A second
// thread reads stats() throughout: each copy must be one consistent moment
// (the per-code counts sum to the totals).
TEST_F(ServerTest, CountsRequestsAndExceptionsByFunctionCode) {
  start();
  std::atomic<bool> done{false};
  std::atomic<std::uint64_t> snapshots{0}, inconsistent{0};
  std::thread reader([&] {
    while (!done) {
      const ModbusServerStats s = server->stats();
      std::uint64_t req = 0, exc = 0;
      for (const auto& [fc, n] : s.requests_by_function) req += n;
      for (const auto& [key, n] : s.exceptions_by_function) exc += n;
      if (req != s.requests || exc != s.exceptions) ++inconsistent;
      ++snapshots;
    }
  });
  // The requests take ~10 ms: let the reader be running before they start
  // (on a loaded machine it may not be scheduled until they are over).
  while (snapshots.load() == 0) std::this_thread::yield();
  const std::int64_t t0 = now_realtime_ns();
  RawClient c(port);
  std::uint16_t tid = 0;
  auto ask = [&](const Bytes& pdu) -> int {  // the reply's function byte, -1 if none
    if (!c.send(mbap(++tid, pdu))) return -1;
    const auto r = c.recv_frame();
    return r && r->size() >= 8 ? (*r)[7] : -1;
  };
  for (int i = 0; i < 3; ++i) EXPECT_EQ(ask(read_pdu(fc::read_input, 0, 10)), 0x04);
  for (int i = 0; i < 2; ++i) EXPECT_EQ(ask(read_pdu(fc::read_holding, kMirrorBase, 4)), 0x03);
  EXPECT_EQ(ask(read_pdu(fc::read_input, kInputCount - 2, 4)), 0x84);  // 02 illegal address
  EXPECT_EQ(ask(read_pdu(fc::read_holding, 0, 0)), 0x83);              // 03 illegal quantity
  EXPECT_EQ(ask({fc::write_single, 0, hr::control, 0, 0}), 0x06);      // a write that is applied
  EXPECT_EQ(ask({fc::write_single, 0, 26, 0, 1}), 0x86);               // 02: not writable
  EXPECT_EQ(ask({fc::write_single, 0, hr::control, 0x80, 0}), 0x86);   // 03: reserved control bit
  EXPECT_EQ(ask({0x07}), 0x87);                                        // 01: unknown function
  EXPECT_EQ(ask({0x83, 0, 0, 0, 1}), 0x83);  // an exception code sent as a request: 01 under 0x83
  EXPECT_EQ(ask({fc::report_server_id}), 0x11);
  // A PDU longer than its function code allows: closed, not counted.
  ASSERT_TRUE(c.send(mbap(++tid, {fc::read_input, 0, 0, 0, 1, 0xFF})));
  EXPECT_TRUE(c.closed_by_peer());
  // Each reply leaves after its request was counted (process() counts before
  // flush()), so the counts are final once the last reply is in.
  done = true;
  reader.join();
  const ModbusServerStats s = server->stats();
  const std::map<std::uint8_t, std::uint64_t> want_req{{0x03, 3}, {0x04, 4}, {0x06, 3},
                                                       {0x07, 1}, {0x11, 1}, {0x83, 1}};
  const std::map<std::pair<std::uint8_t, std::uint8_t>, std::uint64_t> want_ex{
      {{0x03, 0x03}, 1}, {{0x04, 0x02}, 1}, {{0x06, 0x02}, 1}, {{0x06, 0x03}, 1}, {{0x07, 0x01}, 1}, {{0x83, 0x01}, 1}};
  EXPECT_EQ(s.requests_by_function, want_req);
  EXPECT_EQ(s.exceptions_by_function, want_ex);
  EXPECT_EQ(s.requests, 13u);
  EXPECT_EQ(s.exceptions, 6u);
  EXPECT_EQ(s.connections_closed_protocol, 1u);
  EXPECT_GE(s.last_request_realtime_ns, t0);
  EXPECT_LE(s.last_request_realtime_ns, now_realtime_ns());
  EXPECT_GT(snapshots.load(), 0u);
  EXPECT_EQ(inconsistent.load(), 0u) << "a stats() copy mixed two moments";
}

TEST_F(ServerTest, TriggerHandshakeFromALibmodbusClient) {
  start();
  run_publisher(2ms);
  Client c(port);
  ASSERT_TRUE(c.ok());
  ASSERT_TRUE(c.write(hr::control, bit(control_bit::trigger_enable)));
  auto until = [&](auto pred) {
    for (int i = 0; i < 400; ++i) {
      if (pred(c.status())) return true;
      std::this_thread::sleep_for(2ms);
    }
    return false;
  };
  ASSERT_TRUE(until([](std::uint16_t s) { return s & bit(status_bit::trigger_ready); }));
  std::this_thread::sleep_for(20ms);  // let results still in flight from continuous mode land
  const std::uint32_t seq0 = get_u32(c.input(ir::seq_begin, 2).data());
  const std::uint16_t completed0 = c.status() & bit(status_bit::inspection_completed);
  for (std::uint16_t tag = 100; tag < 103; ++tag) {
    ASSERT_TRUE(c.write(hr::trigger_tag, tag));
    ASSERT_TRUE(c.write(hr::control, bit(control_bit::trigger_enable) | bit(control_bit::trigger)));
    ASSERT_TRUE(
        until([](std::uint16_t s) { return (s & bit(status_bit::trigger_ack)) && !(s & bit(status_bit::busy)); }));
    auto block = c.input(0, kBlockSize);
    ASSERT_EQ(block.size(), kBlockSize);
    EXPECT_EQ(get_u32(&block[ir::seq_begin]), seq0 + 1 + (tag - 100u));
    EXPECT_EQ(block[ir::trigger_tag], tag);
    EXPECT_EQ(check_block(block.data(), FloatWordOrder::abcd, true), "");
    EXPECT_NE(block[ir::status] & bit(status_bit::inspection_completed),
              (tag % 2 == 0) ? completed0 : (completed0 ^ bit(status_bit::inspection_completed)));
    ASSERT_TRUE(c.write(hr::control, bit(control_bit::trigger_enable)));
    ASSERT_TRUE(until(
        [](std::uint16_t s) { return !(s & bit(status_bit::trigger_ack)) && (s & bit(status_bit::trigger_ready)); }));
  }
  std::this_thread::sleep_for(30ms);
  EXPECT_EQ(get_u32(c.input(ir::seq_begin, 2).data()), seq0 + 3) << "no measurement without a trigger";
}

TEST_F(ServerTest, BufferedModeQueuesUntilAcknowledged) {
  start();
  Client c(port);
  ASSERT_TRUE(c.ok());
  const std::uint16_t buf = bit(control_bit::buffer_results);
  ASSERT_TRUE(c.write(hr::control, buf));
  for (std::uint64_t k = 1; k <= 12; ++k) store.publish(synthetic_measurement(k));
  ASSERT_TRUE(wait_seq(c, 1));
  for (std::uint32_t expect = 1; expect <= 12; ++expect) {
    auto block = c.input(0, kBlockSize);
    ASSERT_EQ(get_u32(&block[ir::seq_begin]), expect);
    EXPECT_TRUE(block[ir::status] & bit(status_bit::result_valid) || block[ir::n_spheres] == 0);
    EXPECT_EQ(check_block(block.data(), FloatWordOrder::abcd), "");
    ASSERT_TRUE(c.write(hr::control, buf | bit(control_bit::result_ack)));
    ASSERT_TRUE(c.write(hr::control, buf));
  }
  EXPECT_FALSE(c.status() & bit(status_bit::results_overrun));
  EXPECT_FALSE(c.status() & bit(status_bit::result_valid));
}

TEST_F(ServerTest, SmuggledWriteIsRefusedAndTheConnectionClosed) {
  start();
  RawClient raw(port);
  ASSERT_TRUE(raw.connected());
  Bytes pdu = read_pdu(4, 0, 1);
  const Bytes hidden{6, 0, 0, 0, 1};  // write holding 0 = trigger enable
  pdu.insert(pdu.end(), hidden.begin(), hidden.end());
  ASSERT_TRUE(raw.send(mbap(1, pdu)));
  EXPECT_TRUE(raw.closed_by_peer());
  EXPECT_FALSE(control.trigger_mode());
  Client c(port);
  EXPECT_EQ(c.holding(0, 1), std::vector<std::uint16_t>{0});
  EXPECT_GE(server->stats().connections_closed_protocol, 1u);
}

TEST_F(ServerTest, HostileHeadersCloseTheConnection) {
  start();
  const std::vector<Bytes> frames{
      mbap(1, read_pdu(4, 0, 1), 1, std::nullopt, 1),  // protocol id 1
      mbap(1, {}, 1, 0),                               // length 0
      mbap(1, {}, 1, 1),                               // length 1
      mbap(1, {}, 1, 255),                             // length 255
      mbap(1, {}, 1, 0xFFFF),
      mbap(1, {4, 0, 0, 0, 1, 0}),  // read with a trailing byte
  };
  for (const auto& f : frames) {
    RawClient raw(port);
    ASSERT_TRUE(raw.send(f));
    EXPECT_TRUE(raw.closed_by_peer()) << "frame of " << f.size() << " bytes";
  }
  // The server still serves well-formed clients.
  Client c(port);
  EXPECT_EQ(c.input(0, 1), std::vector<std::uint16_t>{kMagic});
}

TEST_F(ServerTest, PipelinedFramesAreAnsweredInOrder) {
  start();
  RawClient raw(port);
  Bytes two = mbap(7, read_pdu(4, 0, 1));
  const Bytes second = mbap(8, read_pdu(4, 1, 1));
  two.insert(two.end(), second.begin(), second.end());
  ASSERT_TRUE(raw.send(two));
  auto a = raw.recv_frame();
  auto b = raw.recv_frame();
  ASSERT_TRUE(a && b);
  ASSERT_EQ(a->size(), 11u);
  ASSERT_EQ(b->size(), 11u);
  EXPECT_EQ((*a)[1], 7);
  EXPECT_EQ(((*a)[9] << 8) | (*a)[10], kMagic);
  EXPECT_EQ((*b)[1], 8);
  EXPECT_EQ(((*b)[9] << 8) | (*b)[10], kMapVersion);
}

TEST_F(ServerTest, TruncatedAndSlowlorisRequestsTimeOut) {
  ModbusConfig cfg;
  cfg.request_timeout_ms = 200;
  start(cfg);
  RawClient truncated(port);
  ASSERT_TRUE(truncated.send({0, 1, 0}));
  RawClient slow(port);
  const Bytes f = mbap(1, read_pdu(4, 0, 1));
  const auto t0 = std::chrono::steady_clock::now();
  bool closed = false;
  for (std::size_t i = 0; i < f.size() && !closed; ++i) {
    slow.send({f[i]});
    closed = slow.closed_by_peer(60ms);  // one byte every 60 ms: never completes in 200 ms
  }
  const auto dt = std::chrono::steady_clock::now() - t0;
  EXPECT_TRUE(closed || slow.closed_by_peer(500ms));
  EXPECT_GE(dt, 150ms) << "a started request gets request_timeout_ms";
  EXPECT_TRUE(truncated.closed_by_peer(500ms));
  EXPECT_GE(server->stats().connections_closed_timeout, 2u);
}

TEST_F(ServerTest, IdleConnectionsAreClosed) {
  ModbusConfig cfg;
  cfg.idle_timeout_ms = 200;
  start(cfg);
  RawClient idle(port);
  ASSERT_TRUE(idle.send(mbap(1, read_pdu(4, 0, 1))));
  ASSERT_TRUE(idle.recv_frame());
  EXPECT_TRUE(idle.closed_by_peer(1500ms));
}

TEST_F(ServerTest, AllowListsAtAcceptAndForWrites) {
  ModbusConfig cfg;
  cfg.allow = {*parse_ip_network("127.0.0.1"), *parse_ip_network("127.0.0.3/32")};
  cfg.write_allow = std::vector<IpNetwork>{*parse_ip_network("127.0.0.1/32")};
  start(cfg);
  RawClient stranger(port, "127.0.0.2");
  EXPECT_TRUE(stranger.closed_by_peer());
  EXPECT_GE(server->stats().connections_refused, 1u);

  RawClient reader(port, "127.0.0.3");
  ASSERT_TRUE(reader.send(mbap(1, {6, 0, 0, 0, 1})));
  auto r = reader.recv_frame();
  ASSERT_TRUE(r && r->size() == 9u);
  EXPECT_EQ((*r)[7], 0x86);
  EXPECT_EQ((*r)[8], 0x01);
  ASSERT_TRUE(reader.send(mbap(2, read_pdu(4, 0, 1))));
  r = reader.recv_frame();
  ASSERT_TRUE(r && r->size() == 11u) << "reading is allowed";
  EXPECT_FALSE(control.trigger_mode());
  EXPECT_EQ(server->stats().writes_refused, 1u);

  Client writer(port);
  EXPECT_TRUE(writer.write(hr::control, bit(control_bit::trigger_enable)));
  EXPECT_TRUE(control.trigger_mode());
}

TEST_F(ServerTest, MaxClients) {
  ModbusConfig cfg;
  cfg.max_clients = 2;
  start(cfg);
  Client a(port), b(port);
  ASSERT_EQ(a.input(0, 1).size(), 1u);
  ASSERT_EQ(b.input(0, 1).size(), 1u);
  RawClient third(port);
  EXPECT_TRUE(third.closed_by_peer());
  EXPECT_EQ(a.input(0, 1).size(), 1u);
}

TEST_F(ServerTest, SilentAndStalledClientsDoNotDelayOthers) {
  start();
  run_publisher(2ms);
  RawClient silent(port);
  RawClient half(port);
  ASSERT_TRUE(half.send({0, 1, 0, 0, 0, 6, 1, 4}));  // a started request that never completes
  RawClient nonreader(port);                         // pipelines requests and never reads a reply
  Bytes burst;
  for (int i = 0; i < 40; ++i) {
    const Bytes f = mbap(static_cast<std::uint16_t>(i), read_pdu(4, 0, kBlockSize));
    burst.insert(burst.end(), f.begin(), f.end());
  }
  nonreader.send(burst);
  Client c(port);
  ASSERT_TRUE(c.ok());
  auto worst = std::chrono::steady_clock::duration::zero();
  for (int i = 0; i < 200; ++i) {
    const auto t = std::chrono::steady_clock::now();
    ASSERT_EQ(c.input(0, kBlockSize).size(), kBlockSize);
    worst = std::max(worst, std::chrono::steady_clock::now() - t);
  }
  EXPECT_LT(worst, 100ms) << "worst reply " << std::chrono::duration<double, std::milli>(worst).count() << " ms";
}

TEST_F(ServerTest, RateLimitSlowsAHammeringClient) {
  ModbusConfig cfg;
  cfg.max_requests_per_s = 50;  // bucket of 5
  start(cfg);
  Client c(port);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 30; ++i) ASSERT_EQ(c.input(0, 1).size(), 1u);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 400ms) << "30 requests at 50/s with a burst of 5 take >= 0.5 s";
}

TEST_F(ServerTest, FullBlockReadsNeverMixTwoResultsUnderLoad) {
  ModbusConfig cfg;
  cfg.max_requests_per_s = 1000000;
  cfg.float_word_order = FloatWordOrder::cdab;
  start(cfg);
  run_publisher(std::chrono::microseconds(1000));  // 1 kHz, 40x a 25 fps camera
  std::atomic<std::uint64_t> reads{0}, mixed{0}, distinct{0};
  std::string first_error;
  std::mutex err_mu;
  auto reader = [&](bool via_mirror) {
    Client c(port);
    if (!c.ok()) {
      ++mixed;
      return;
    }
    std::uint32_t last = 0;
    const auto end = std::chrono::steady_clock::now() + 2s;
    while (std::chrono::steady_clock::now() < end) {
      auto b = via_mirror ? c.holding(kMirrorBase, kBlockSize) : c.input(0, kBlockSize);
      if (b.size() != kBlockSize) {
        ++mixed;
        continue;
      }
      ++reads;
      const std::string e = check_block(b.data(), FloatWordOrder::cdab);
      if (!e.empty()) {
        ++mixed;
        std::lock_guard lk(err_mu);
        if (first_error.empty()) first_error = e;
      }
      const std::uint32_t s = get_u32(&b[ir::seq_begin]);
      if (s != last) ++distinct;
      last = s;
    }
  };
  std::thread t1(reader, false), t2(reader, true);
  t1.join();
  t2.join();
  EXPECT_EQ(mixed.load(), 0u) << first_error;
  EXPECT_GT(reads.load(), 1000u);
  EXPECT_GT(distinct.load(), 500u) << "results really changed under the readers";
  EXPECT_GT(published.load(), 1000u);
}

TEST_F(ServerTest, ListenerOutlivesTheServer) {
  // The server's ResultStore listener outlives the server (the store has no
  // removal). Publishing after the server is gone must neither touch it (the
  // sanitizer tree turns a use-after-free into a failure here) nor disturb a
  // new server on the same store, which must serve the newest result.
  start();
  server->stop();
  server.reset();
  const auto r = store.publish(synthetic_measurement(1));
  ASSERT_TRUE(r);
  EXPECT_EQ(store.latest()->result_seq, r->result_seq);
  start();
  store.publish(synthetic_measurement(2));
  Client c(port);
  ASSERT_TRUE(c.ok());
  EXPECT_TRUE(wait_seq(c, static_cast<std::uint32_t>(r->result_seq + 1)))
      << "a new server on the same store serves the result published after it started";
}

}  // namespace
