#include "modbus/plc_state.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace sphered::modbus {

namespace {
constexpr std::uint16_t bit(int b) { return static_cast<std::uint16_t>(1u << b); }
}  // namespace

std::uint64_t TriggerGate::issue(std::uint16_t tag) {
  std::lock_guard lk(mu_);
  control_.trigger(tag);
  return ++issued_;
}

TriggerGate::Observation TriggerGate::observe() const {
  std::lock_guard lk(mu_);
  return {issued_, control_.trigger_pending()};
}

PlcStateMachine::PlcStateMachine(const ModbusConfig& config, StatusBoard& status, MeasurementControl& control,
                                 TriggerGate& gate, SteadyTime start)
    : cfg_(config),
      pairs_(config.effective_distance_pairs()),
      board_(status),
      control_(control),
      gate_(gate),
      start_(start),
      now_(start) {
  encode_result(nullptr, pairs_, cfg_.float_word_order, image_);
  // The control register starts at 0 (continuous, online, unbuffered): make
  // MeasurementControl agree, whatever state a previous server left.
  control_.set_trigger_mode(false);
  control_.set_offline(false);
  refresh_status();
}

bool PlcStateMachine::buffered() const { return holding_[hr::control] & bit(control_bit::buffer_results); }
bool PlcStateMachine::trigger_mode() const { return holding_[hr::control] & bit(control_bit::trigger_enable); }

bool PlcStateMachine::trigger_ready() const {
  if (!trigger_mode() || busy_ || ack_ || control_.offline()) return false;
  if (!board_.running.load() || !board_.camera_ok.load()) return false;
  if (buffered() && queue_.size() >= static_cast<std::size_t>(cfg_.result_queue_depth)) return false;
  return true;
}

void PlcStateMachine::show(const std::shared_ptr<const PublishedResult>& r) {
  if (r == shown_) return;
  shown_ = r;
  shown_at_ = now_;
  shown_answers_trigger_ = false;
  encode_result(r.get(), pairs_, cfg_.float_word_order, image_);
  image_[ir::base_recorded_pose] = have_recorded_ && r && r->result_seq == recorded_seq_ ? recorded_index_ : 0;
  completed_toggle_ = !completed_toggle_;
}

void PlcStateMachine::on_result(const ResultEvent& ev) {
  if (!ev.result) return;
  ++counters_.results_seen;
  latest_ = ev.result;
  const bool answers = busy_ && ev.trigger.issued >= awaited_trigger_ && !ev.trigger.pending;
  if (answers) {
    busy_ = false;
    // This result answers the trigger: record it with the pose latched then.
    if (recorder_ && latched_pose_.index != 0) {
      bool ok = false;
      try {
        ok = recorder_(latched_pose_, *ev.result);
      } catch (const std::exception& e) {
        spdlog::warn("modbus: recording robot pose {} failed: {}", latched_pose_.index, e.what());
      }
      if (ok) {
        have_recorded_ = true;
        recorded_seq_ = ev.result->result_seq;
        recorded_index_ = latched_pose_.index;
      }
    }
    latched_pose_ = {};
  }
  if (!buffered()) {
    show(ev.result);
    if (answers) shown_answers_trigger_ = true;
    return;
  }
  if (queue_.size() >= static_cast<std::size_t>(cfg_.result_queue_depth)) {
    // Keep what the PLC has not seen yet; the newest result is the one lost.
    ++counters_.results_dropped_overrun;
    if (!overrun_)
      spdlog::warn("modbus: buffered results queue full ({}): result {} dropped, overrun set", cfg_.result_queue_depth,
                   ev.result->result_seq);
    overrun_ = true;
    return;
  }
  queue_.push_back(ev.result);
  if (queue_.size() == 1) show(queue_.front());
}

void PlcStateMachine::tick(SteadyTime now) {
  if (now > now_) now_ = now;
  heartbeat_ = static_cast<std::uint32_t>(std::chrono::duration_cast<std::chrono::seconds>(now_ - start_).count());
  if (cfg_.plc_watchdog_ms > 0 && wd_armed_ && !wd_expired_ &&
      now_ - wd_last_change_ >= std::chrono::milliseconds(cfg_.plc_watchdog_ms)) {
    wd_expired_ = true;
    ++counters_.watchdog_trips;
    spdlog::warn("modbus: PLC heartbeat (holding {}) unchanged for {} ms: PLC watchdog error", hr::plc_heartbeat,
                 cfg_.plc_watchdog_ms);
  }
}

SteadyTime PlcStateMachine::next_deadline() const {
  SteadyTime t = start_ + std::chrono::seconds(static_cast<std::int64_t>(heartbeat_) + 1);
  if (cfg_.plc_watchdog_ms > 0 && wd_armed_ && !wd_expired_)
    t = std::min(t, wd_last_change_ + std::chrono::milliseconds(cfg_.plc_watchdog_ms));
  return t;
}

std::chrono::milliseconds PlcStateMachine::max_age() const {
  return std::chrono::milliseconds(cfg_.result_max_age_ms > 0 ? cfg_.result_max_age_ms : 2000);
}

// A shown result that is no longer what the camera sees now. Buffered mode
// is exempt: its queue is a history the PLC asked for, each entry with its own
// frame timestamp, and stays until acknowledged.
bool PlcStateMachine::result_stale() const {
  if (!shown_ || buffered()) return false;
  if (control_.offline() || !board_.running.load()) return true;
  if (trigger_mode()) return !shown_answers_trigger_;
  return !board_.camera_ok.load() || now_ - shown_at_ > max_age();
}

void PlcStateMachine::refresh_status() {
  std::uint16_t s = 0;
  const auto set = [&](int b, bool on) {
    if (on) s = static_cast<std::uint16_t>(s | bit(b));
  };
  ErrorCode err = board_.snapshot().error;
  if (err == ErrorCode::none && wd_expired_) err = ErrorCode::plc_watchdog;
  const bool stale = result_stale();
  const bool result_valid = shown_ && shown_->measurement.status == MeasureStatus::ok && !stale &&
                            !(busy_ && !buffered()) && (!buffered() || !queue_.empty());
  set(status_bit::running, board_.running.load());
  set(status_bit::camera_ok, board_.camera_ok.load());
  set(status_bit::calibration_valid, board_.calibration_valid.load());
  set(status_bit::result_valid, result_valid);
  set(status_bit::busy, busy_);
  set(status_bit::trigger_ready, trigger_ready());
  set(status_bit::trigger_ack, ack_);
  set(status_bit::error, err != ErrorCode::none);
  set(status_bit::inspection_completed, completed_toggle_);
  set(status_bit::heartbeat, heartbeat_ & 1u);
  set(status_bit::results_overrun, overrun_);
  set(status_bit::offline, control_.offline());
  set(status_bit::result_stale, stale);
  set(status_bit::output_failing, board_.output_failing.load());
  set(status_bit::scale_alarm,
      shown_ && std::any_of(shown_->measurement.targets.begin(), shown_->measurement.targets.end(),
                            [](const TargetResult& t) { return t.scale_alarm; }));
  image_[ir::status] = s;
  image_[ir::error_code] = static_cast<std::uint16_t>(err);
  put_u32(&image_[ir::heartbeat], heartbeat_);
}

const RegisterBlock& PlcStateMachine::image() {
  refresh_status();
  return image_;
}

std::uint8_t PlcStateMachine::read_input(std::uint16_t addr, std::uint16_t count, std::uint16_t* out) {
  if (count == 0 || addr >= kInputCount || count > kInputCount - addr) return ex::illegal_address;
  refresh_status();
  std::copy_n(image_.begin() + addr, count, out);
  return ex::none;
}

std::uint8_t PlcStateMachine::read_holding(std::uint16_t addr, std::uint16_t count, std::uint16_t* out) {
  if (count == 0) return ex::illegal_address;
  if (addr < kWritableCount && count <= kWritableCount - addr) {
    std::copy_n(holding_.begin() + addr, count, out);
    return ex::none;
  }
  if (addr >= kMirrorBase && addr - kMirrorBase < kInputCount && count <= kInputCount - (addr - kMirrorBase))
    return read_input(static_cast<std::uint16_t>(addr - kMirrorBase), count, out);
  return ex::illegal_address;
}

std::uint8_t PlcStateMachine::write_holding(std::uint16_t addr, std::span<const std::uint16_t> values) {
  if (values.empty() || addr >= kWritableCount || values.size() > static_cast<std::size_t>(kWritableCount - addr))
    return ex::illegal_address;
  if (addr == hr::control && (values[0] & ~control_bit::kDefinedMask)) return ex::illegal_value;
  // Tag and heartbeat land before the control word, so one FC16 write of
  // {control, tag} triggers with the new tag.
  for (std::size_t i = 0; i < values.size(); ++i) {
    const auto a = static_cast<std::uint16_t>(addr + i);
    if (a == hr::control) continue;
    if (a == hr::plc_heartbeat && (!wd_armed_ || values[i] != holding_[a])) {
      wd_armed_ = true;
      wd_last_change_ = now_;
      if (wd_expired_) spdlog::info("modbus: PLC heartbeat changes again: PLC watchdog error cleared");
      wd_expired_ = false;
    }
    holding_[a] = values[i];
  }
  if (addr == hr::control) apply_control(values[0]);
  return ex::none;
}

void PlcStateMachine::apply_control(std::uint16_t v) {
  const std::uint16_t old = holding_[hr::control];
  holding_[hr::control] = v;
  const auto rose = [&](int b) { return (v & bit(b)) && !(old & bit(b)); };
  const auto fell = [&](int b) { return !(v & bit(b)) && (old & bit(b)); };

  if (rose(control_bit::trigger_enable)) control_.set_trigger_mode(true);
  if (fell(control_bit::trigger_enable)) {
    control_.set_trigger_mode(false);  // also drops a pending trigger
    busy_ = ack_ = false;
  }
  if (rose(control_bit::set_offline) || fell(control_bit::set_offline))
    control_.set_offline(v & bit(control_bit::set_offline));
  if (rose(control_bit::buffer_results)) queue_.clear();  // only results from now on are queued
  if (fell(control_bit::buffer_results)) {
    queue_.clear();
    overrun_ = false;
    if (latest_) show(latest_);
  }
  if (rose(control_bit::clear_error)) {
    board_.clear_error();
    overrun_ = false;
    wd_expired_ = false;
    wd_last_change_ = now_;  // a still-silent PLC trips again one period later
  }
  if (rose(control_bit::result_ack) && buffered() && !queue_.empty()) {
    queue_.pop_front();
    if (!queue_.empty()) show(queue_.front());
  }
  if (rose(control_bit::trigger)) {
    if (trigger_ready()) {
      awaited_trigger_ = gate_.issue(holding_[hr::trigger_tag]);
      latched_pose_.index = holding_[hr::pose_index];
      latched_pose_.convention = holding_[hr::pose_convention];
      for (int k = 0; k < hr::kPoseValues; ++k)
        latched_pose_.values[static_cast<std::size_t>(k)] =
            get_f32(&holding_[hr::pose_values + 2 * k], cfg_.float_word_order);
      busy_ = ack_ = true;
      ++counters_.triggers_accepted;
    } else {
      ++counters_.triggers_ignored;
    }
  }
  if (fell(control_bit::trigger)) ack_ = false;
}

}  // namespace sphered::modbus
