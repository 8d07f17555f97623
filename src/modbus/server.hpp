#pragma once
// The Modbus TCP server: the PLC's view of sphered (register map v1, see
// register_map.hpp and docs/modbus.md).
//
// The server does its own MBAP framing and PDU handling (mbap.hpp); libmodbus
// is not used on the server side because it ignores the MBAP length field and
// blocks in modbus_receive(). One poll()-based thread serves every client, so a
// stalled or slow client cannot hold up the others.
//
// Threading:
//  * Constructor, start(), stop() and the destructor: from one owning thread.
//  * start() binds and listens on the calling thread (so a port clash is a
//    StartupError there), then spawns the poll thread. stop() joins it.
//  * The poll thread owns all protocol state (PlcStateMachine, register image,
//    connections). It is the only thread that reads or writes the image, and
//    every reply is built from one image, so a reply never mixes two results.
//  * The server registers a listener on the ResultStore. The listener runs on
//    the measurement thread (inside ResultStore::publish), only queues the
//    result and wakes the poll thread, and stays harmless after stop() and
//    after the server is destroyed (the ResultStore may outlive the server).
//  * stats() may be called from any thread: the poll thread updates the
//    counters under a mutex, stats() copies them under the same mutex, so a
//    reader sees every counter of one moment (requests_by_function sums to
//    requests).
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <thread>
#include <utility>

#include "modbus/modbus_config.hpp"
#include "sphered/state/result_store.hpp"
#include "sphered/state/status.hpp"

namespace sphered {
namespace modbus {
struct RobotPoseSample;
}

struct ModbusServerStats {
  std::uint64_t connections_accepted = 0;
  std::uint64_t connections_refused = 0;          // not in modbus.allow, or max_clients reached
  std::uint64_t connections_closed_protocol = 0;  // malformed framing (bad protocol id, length, mismatch)
  std::uint64_t connections_closed_timeout = 0;   // idle or partial-request timeout
  std::uint64_t connections_evicted = 0;          // idle longest when a new client found every slot taken
  std::uint64_t requests = 0;                     // requests answered (a framing violation closes instead: not counted)
  std::uint64_t exceptions = 0;                   // exception responses sent
  // The same two by the request's function code byte as sent (0x00..0xFF; an
  // unknown code is counted under its own value), and the exceptions also by
  // the exception code sent (mbap.hpp, namespace ex). Both hold only codes
  // seen, so they are bounded (256 and 256 x 5 entries) whatever a client sends.
  std::map<std::uint8_t, std::uint64_t> requests_by_function;
  std::map<std::pair<std::uint8_t, std::uint8_t>, std::uint64_t> exceptions_by_function;  // (function, exception)
  std::int64_t last_request_realtime_ns = 0;  // CLOCK_REALTIME of the last request answered; 0 = none yet
  std::uint64_t writes_refused = 0;           // writes from clients outside modbus.write_allow
  std::uint64_t results_seen = 0;
  std::uint64_t results_dropped_overrun = 0;  // buffered mode: queue full
  std::uint32_t clients_now = 0;
};

class ModbusServer {
 public:
  ModbusServer(const ModbusConfig& config, ResultStore& results, StatusBoard& status, MeasurementControl& control);
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  // Binds modbus.listen:modbus.port and starts the poll thread. Throws
  // StartupError if the address is invalid or cannot be bound. Idempotent
  // calls are not allowed: start() once per server.
  void start();
  // Live registration capture (plc_state.hpp): called on the poll thread with
  // each triggered result and the robot pose latched with its trigger. Set
  // before start().
  void set_pose_recorder(std::function<bool(const modbus::RobotPoseSample&, const PublishedResult&)> r);
  // Closes every connection and joins the poll thread. Safe to call twice.
  void stop();

  // The bound TCP port (useful with port 0); 0 before start().
  std::uint16_t port() const { return bound_port_.load(); }
  ModbusServerStats stats() const;

  // Configuration reload: replaces modbus.allow and modbus.write_allow. The
  // poll thread applies them within its poll period (250 ms): new connections
  // are checked against the new lists, open connections from clients the new
  // allow list refuses are closed, and every open connection's write
  // permission is decided again. Any thread.
  void set_access(std::vector<IpNetwork> allow, std::optional<std::vector<IpNetwork>> write_allow);

  struct Impl;  // public only so the implementation's helpers can name it

 private:
  std::unique_ptr<Impl> impl_;
  std::atomic<std::uint16_t> bound_port_{0};
};

}  // namespace sphered
