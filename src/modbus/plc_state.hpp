#pragma once
// The PLC-facing state machine: register image, trigger/acknowledge
// handshake, buffered results queue, heartbeat and PLC watchdog. It knows
// nothing about sockets; time comes in as arguments so tests drive it with a
// fake clock. See docs/modbus.md for the handshake timing diagram.
//
// Threading: PlcStateMachine is used by one thread only (the server's poll
// thread). TriggerGate is the one piece shared with the measurement thread.
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <utility>
#include <vector>

#include "modbus/mbap.hpp"
#include "modbus/modbus_config.hpp"
#include "modbus/register_image.hpp"
#include "sphered/state/result_store.hpp"
#include "sphered/state/status.hpp"

namespace sphered::modbus {

using SteadyTime = std::chrono::steady_clock::time_point;

// Tells which published result answers which trigger. issue() (poll thread)
// and observe() (measurement thread, in the ResultStore listener, i.e. between
// two MeasurementControl::on_frame() calls) are serialised by one mutex, so a
// result observed with issued >= n and no trigger pending was measured after
// on_frame() consumed trigger n: it is trigger n's answer.
class TriggerGate {
 public:
  explicit TriggerGate(MeasurementControl& control) : control_(control) {}
  struct Observation {
    std::uint64_t issued = 0;  // triggers handed to MeasurementControl so far
    bool pending = false;      // the last one not yet consumed by on_frame()
  };
  // Hands a trigger to the measurement thread; returns its number (1, 2, ...).
  std::uint64_t issue(std::uint16_t tag);
  Observation observe() const;

 private:
  mutable std::mutex mu_;
  MeasurementControl& control_;
  std::uint64_t issued_ = 0;
};

// A robot flange pose from holding 10..25 (live registration capture,
// docs/registration.md), latched at an accepted trigger's rising edge.
struct RobotPoseSample {
  std::uint16_t index = 0;                       // holding 10: the robot's pose number (0 = do not record)
  std::uint16_t convention = 0;                  // holding 11: 1 kuka, 2 abb, 3 fanuc, 4 ur
  std::array<double, hr::kPoseValues> values{};  // holding 12..25, decoded float32
};
// Called on the poll thread with the pose and the result that answers its
// trigger; returns whether the pair was recorded (input 337 then shows the
// index). Must not block for long and must not throw.
using PoseRecorder = std::function<bool(const RobotPoseSample&, const PublishedResult&)>;

struct ResultEvent {
  std::shared_ptr<const PublishedResult> result;
  TriggerGate::Observation trigger;
};

struct PlcCounters {
  std::uint64_t results_seen = 0;
  std::uint64_t results_dropped_overrun = 0;
  std::uint64_t triggers_accepted = 0;
  std::uint64_t triggers_ignored = 0;  // rising edge while not trigger ready
  std::uint64_t watchdog_trips = 0;
};

class PlcStateMachine final : public RegisterBackend {
 public:
  PlcStateMachine(const ModbusConfig& config, StatusBoard& status, MeasurementControl& control, TriggerGate& gate,
                  SteadyTime start);

  // A result was published (in publish order).
  void on_result(const ResultEvent& ev);
  // Advances heartbeat and watchdog to `now`; call before each request and
  // whenever next_deadline() passes.
  void tick(SteadyTime now);
  SteadyTime next_deadline() const;

  std::uint8_t read_input(std::uint16_t addr, std::uint16_t count, std::uint16_t* out) override;
  std::uint8_t read_holding(std::uint16_t addr, std::uint16_t count, std::uint16_t* out) override;
  std::uint8_t write_holding(std::uint16_t addr, std::span<const std::uint16_t> values) override;

  // The block as a read of input registers 0..121 would return it now.
  const RegisterBlock& image();
  const PlcCounters& counters() const { return counters_; }
  // Live registration capture: set before results arrive (poll thread).
  void set_pose_recorder(PoseRecorder r) { recorder_ = std::move(r); }
  std::size_t queued() const { return queue_.size(); }

 private:
  void apply_control(std::uint16_t value);
  void show(const std::shared_ptr<const PublishedResult>& r);
  void refresh_status();
  bool trigger_ready() const;
  bool buffered() const;
  bool trigger_mode() const;
  bool result_stale() const;
  std::chrono::milliseconds max_age() const;

  ModbusConfig cfg_;
  std::vector<std::pair<int, int>> pairs_;
  StatusBoard& board_;
  MeasurementControl& control_;
  TriggerGate& gate_;
  SteadyTime start_, now_;

  RegisterBlock image_{};
  std::array<std::uint16_t, kWritableCount> holding_{};

  std::shared_ptr<const PublishedResult> shown_;              // the result in the registers
  std::shared_ptr<const PublishedResult> latest_;             // newest seen, shown when leaving buffered mode
  std::deque<std::shared_ptr<const PublishedResult>> queue_;  // buffered: unacknowledged, front is shown
  SteadyTime shown_at_{};               // when shown_ was put in the registers (poll-thread clock)
  bool shown_answers_trigger_ = false;  // trigger mode: shown_ is the answer to the last accepted trigger
  bool completed_toggle_ = false;
  bool busy_ = false, ack_ = false;
  std::uint64_t awaited_trigger_ = 0;
  bool overrun_ = false;
  bool wd_armed_ = false, wd_expired_ = false;
  SteadyTime wd_last_change_{};
  std::uint32_t heartbeat_ = 0;
  PlcCounters counters_;
  PoseRecorder recorder_;
  RobotPoseSample latched_pose_;    // of the trigger being answered
  std::uint64_t recorded_seq_ = 0;  // result that carries the recorded pose
  std::uint16_t recorded_index_ = 0;
  bool have_recorded_ = false;
};

}  // namespace sphered::modbus
