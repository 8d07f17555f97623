// PlcStateMachine with a fake clock: handshake, buffered queue, heartbeat,
// watchdog, register addressing and the encoded result fields.
#include <gtest/gtest.h>

#include <cmath>

#include "modbus_test_util.hpp"
#include "modbus/plc_state.hpp"

using namespace sphered;
using namespace sphered::modbus;
using namespace std::chrono_literals;
using sphered::modbus::testing::check_block;
using sphered::modbus::testing::synthetic_measurement;

namespace {

constexpr std::uint16_t bit(int b) { return static_cast<std::uint16_t>(1u << b); }

class PlcStateTest : public ::testing::Test {
 protected:
  void make(ModbusConfig cfg = {}) {
    cfg_ = cfg;
    status.running = true;
    status.camera_ok = true;
    status.calibration_valid = true;
    sm = std::make_unique<PlcStateMachine>(cfg_, status, control, gate, t0);
  }
  // What the measurement thread does for one frame: ask MeasurementControl,
  // measure if told to, publish (the listener observes the gate).
  bool frame() {
    const auto d = control.on_frame();
    if (!d.measure) return false;
    Measurement m = synthetic_measurement(++k);
    if (d.triggered) m.trigger_tag = d.tag;
    auto r = store.publish(std::move(m));
    sm->on_result({r, gate.observe()});
    return true;
  }
  std::uint16_t reg(std::uint16_t a) { return sm->image()[a]; }
  bool st(int b) { return reg(ir::status) & bit(b); }
  void write(std::uint16_t a, std::uint16_t v) { ASSERT_EQ(sm->write_holding(a, std::span(&v, 1)), ex::none); }
  void control_word(std::uint16_t v) { write(hr::control, v); }
  std::uint32_t seq() { return get_u32(&sm->image()[ir::seq_begin]); }

  ModbusConfig cfg_;
  StatusBoard status;
  MeasurementControl control;
  TriggerGate gate{control};
  ResultStore store;
  SteadyTime t0{std::chrono::seconds(1000)};
  std::unique_ptr<PlcStateMachine> sm;
  std::uint64_t k = 0;
};

TEST_F(PlcStateTest, InitialImageHasMagicVersionAndNaNSlots) {
  make();
  const auto& b = sm->image();
  EXPECT_EQ(b[ir::magic], 0x5350);
  EXPECT_EQ(b[ir::map_version], 1);
  EXPECT_EQ(get_u32(&b[ir::seq_begin]), 0u);
  EXPECT_EQ(b[ir::n_spheres], 0);
  for (int i = 0; i < 32; ++i) EXPECT_TRUE(std::isnan(get_f32(&b[ir::spheres + 2 * i], FloatWordOrder::abcd)));
  for (int j = 0; j < 8; ++j) EXPECT_TRUE(std::isnan(get_f32(&b[ir::distances + 2 * j], FloatWordOrder::abcd)));
  for (int r = ir::reserved; r <= ir::reserved_end; ++r) EXPECT_EQ(b[r], 0);
  EXPECT_TRUE(st(status_bit::running));
  EXPECT_TRUE(st(status_bit::camera_ok));
  EXPECT_FALSE(st(status_bit::result_valid));
  EXPECT_FALSE(st(status_bit::trigger_ready));  // continuous mode
}

TEST_F(PlcStateTest, ContinuousModeShowsEveryResultAndTogglesCompleted) {
  make();
  ASSERT_TRUE(frame());
  EXPECT_EQ(seq(), 1u);
  const bool c1 = st(status_bit::inspection_completed);
  ASSERT_TRUE(frame());
  EXPECT_EQ(seq(), 2u);
  EXPECT_NE(st(status_bit::inspection_completed), c1);
  EXPECT_TRUE(st(status_bit::result_valid));
  EXPECT_EQ(check_block(sm->image().data(), FloatWordOrder::abcd), "");
  // Result 2 has 2 spheres: both valid, distance slot 0 filled, slot 1 NaN.
  const auto& b = sm->image();
  EXPECT_EQ(b[ir::n_spheres], 2);
  EXPECT_EQ(b[ir::valid_bits], 0b11);
  EXPECT_EQ(b[ir::n_distances], 1);
  const Measurement m = synthetic_measurement(2);
  EXPECT_FLOAT_EQ(get_f32(&b[ir::distances], FloatWordOrder::abcd), static_cast<float>(m.distances[0].d_mm));
  EXPECT_TRUE(std::isnan(get_f32(&b[ir::distances + 2], FloatWordOrder::abcd)));
  EXPECT_FLOAT_EQ(get_f32(&b[ir::spheres + 6], FloatWordOrder::abcd), 0.01f);  // rms of sphere 0
}

TEST_F(PlcStateTest, NoSphereResultIsPublishedButNotValid) {
  make();
  k = 8;  // next synthetic result (9) has 9 % 9 = 0 spheres
  ASSERT_TRUE(frame());
  EXPECT_EQ(seq(), 1u);
  EXPECT_EQ(reg(ir::n_spheres), 0);
  EXPECT_FALSE(st(status_bit::result_valid));
}

TEST_F(PlcStateTest, HeartbeatCountsSecondsAndToggles) {
  make();
  sm->tick(t0 + 999ms);
  EXPECT_EQ(get_u32(&sm->image()[ir::heartbeat]), 0u);
  EXPECT_FALSE(st(status_bit::heartbeat));
  EXPECT_EQ(sm->next_deadline(), t0 + 1s);
  sm->tick(t0 + 1s);
  EXPECT_EQ(get_u32(&sm->image()[ir::heartbeat]), 1u);
  EXPECT_TRUE(st(status_bit::heartbeat));
  sm->tick(t0 + 7500ms);
  EXPECT_EQ(get_u32(&sm->image()[ir::heartbeat]), 7u);
  sm->tick(t0 + 5s);  // time never runs backwards
  EXPECT_EQ(get_u32(&sm->image()[ir::heartbeat]), 7u);
}

TEST_F(PlcStateTest, TriggerHandshakeLikeASmartCamera) {
  make();
  control_word(bit(control_bit::trigger_enable));
  EXPECT_TRUE(control.trigger_mode());
  EXPECT_FALSE(frame()) << "trigger mode: untriggered frames are not measured";
  EXPECT_TRUE(st(status_bit::trigger_ready));
  EXPECT_FALSE(st(status_bit::busy));

  write(hr::trigger_tag, 4242);
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::trigger));
  EXPECT_TRUE(st(status_bit::trigger_ack));
  EXPECT_TRUE(st(status_bit::busy));
  EXPECT_FALSE(st(status_bit::trigger_ready));
  EXPECT_FALSE(st(status_bit::result_valid));
  EXPECT_TRUE(control.trigger_pending());
  const bool completed = st(status_bit::inspection_completed);

  ASSERT_TRUE(frame());
  EXPECT_FALSE(st(status_bit::busy));
  EXPECT_TRUE(st(status_bit::trigger_ack)) << "ack stays until the PLC drops the trigger";
  EXPECT_TRUE(st(status_bit::result_valid));
  EXPECT_NE(st(status_bit::inspection_completed), completed);
  EXPECT_EQ(seq(), 1u);
  EXPECT_EQ(reg(ir::trigger_tag), 4242);
  EXPECT_FALSE(st(status_bit::trigger_ready)) << "not ready again before the trigger is dropped";

  control_word(bit(control_bit::trigger_enable));
  EXPECT_FALSE(st(status_bit::trigger_ack));
  EXPECT_TRUE(st(status_bit::trigger_ready));
  EXPECT_FALSE(frame());
  EXPECT_EQ(sm->counters().triggers_accepted, 1u);
}

TEST_F(PlcStateTest, TriggerWhileBusyIsIgnored) {
  make();
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::trigger));
  EXPECT_TRUE(st(status_bit::busy));
  control_word(bit(control_bit::trigger_enable));  // drop before the result
  EXPECT_FALSE(st(status_bit::trigger_ack));
  EXPECT_TRUE(st(status_bit::busy));
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::trigger));
  EXPECT_FALSE(st(status_bit::trigger_ack));
  EXPECT_EQ(sm->counters().triggers_ignored, 1u);
  ASSERT_TRUE(frame());
  EXPECT_FALSE(frame()) << "exactly one measurement for the accepted trigger";
  EXPECT_FALSE(st(status_bit::busy));
}

TEST_F(PlcStateTest, ResultMeasuredBeforeTheTriggerDoesNotAnswerIt) {
  make();
  // A frame decided in continuous mode is still being measured when the PLC
  // switches to trigger mode and triggers: its result must not end busy.
  const auto d = control.on_frame();
  ASSERT_TRUE(d.measure);
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::trigger));
  auto r = store.publish(synthetic_measurement(++k));
  sm->on_result({r, gate.observe()});
  EXPECT_TRUE(st(status_bit::busy));
  ASSERT_TRUE(frame());
  EXPECT_FALSE(st(status_bit::busy));
  EXPECT_EQ(seq(), 2u);
}

TEST_F(PlcStateTest, TriggerNotReadyWhileCameraDownOrOffline) {
  make();
  control_word(bit(control_bit::trigger_enable));
  status.camera_ok = false;
  EXPECT_FALSE(st(status_bit::trigger_ready));
  status.camera_ok = true;
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::set_offline));
  EXPECT_TRUE(control.offline());
  EXPECT_TRUE(st(status_bit::offline));
  EXPECT_FALSE(st(status_bit::trigger_ready));
  control_word(bit(control_bit::trigger_enable));
  EXPECT_FALSE(control.offline());
  EXPECT_TRUE(st(status_bit::trigger_ready));
  control_word(0);
  EXPECT_FALSE(control.trigger_mode());
}

TEST_F(PlcStateTest, BufferedResultsStayUntilAcknowledged) {
  make();
  ASSERT_TRUE(frame());  // before buffering: shown, not queued
  const std::uint16_t buf = bit(control_bit::buffer_results);
  control_word(buf);
  EXPECT_FALSE(st(status_bit::result_valid)) << "nothing unacknowledged yet";
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(frame());  // seq 2, 3, 4
  EXPECT_EQ(seq(), 2u);
  EXPECT_TRUE(st(status_bit::result_valid));
  EXPECT_EQ(sm->queued(), 3u);
  control_word(buf | bit(control_bit::result_ack));
  EXPECT_EQ(seq(), 3u);
  control_word(buf);
  EXPECT_EQ(seq(), 3u) << "only the rising edge acknowledges";
  control_word(buf | bit(control_bit::result_ack));
  control_word(buf);
  EXPECT_EQ(seq(), 4u);
  control_word(buf | bit(control_bit::result_ack));
  EXPECT_EQ(seq(), 4u) << "the last result stays in the registers";
  EXPECT_FALSE(st(status_bit::result_valid));
  control_word(buf);
  ASSERT_TRUE(frame());
  EXPECT_EQ(seq(), 5u);
  EXPECT_TRUE(st(status_bit::result_valid));
}

TEST_F(PlcStateTest, FullQueueSetsOverrunKeepsOldestAndBlocksTriggers) {
  ModbusConfig c;
  c.result_queue_depth = 8;
  make(c);
  const std::uint16_t mode = bit(control_bit::buffer_results) | bit(control_bit::trigger_enable);
  control_word(mode);
  for (int i = 0; i < 8; ++i) {
    control_word(mode | bit(control_bit::trigger));
    ASSERT_TRUE(frame());
    control_word(mode);
  }
  EXPECT_FALSE(st(status_bit::results_overrun));
  EXPECT_FALSE(st(status_bit::trigger_ready)) << "queue full";
  // Continuous mode with a full queue: the newest results are the ones lost.
  control_word(bit(control_bit::buffer_results));
  ASSERT_TRUE(frame());
  EXPECT_TRUE(st(status_bit::results_overrun));
  EXPECT_EQ(sm->counters().results_dropped_overrun, 1u);
  EXPECT_EQ(seq(), 1u);
  control_word(bit(control_bit::buffer_results) | bit(control_bit::clear_error));
  EXPECT_FALSE(st(status_bit::results_overrun));
  // Leaving buffered mode shows the newest result.
  control_word(0);
  EXPECT_EQ(seq(), 9u);
  EXPECT_EQ(sm->queued(), 0u);
}

TEST_F(PlcStateTest, PlcWatchdogReportsAStoppedHeartbeat) {
  ModbusConfig c;
  c.plc_watchdog_ms = 500;
  make(c);
  sm->tick(t0 + 10s);
  EXPECT_EQ(reg(ir::error_code), 0) << "not armed before the PLC first writes its heartbeat";
  write(hr::plc_heartbeat, 1);
  sm->tick(t0 + 10s + 499ms);
  EXPECT_EQ(reg(ir::error_code), 0);
  write(hr::plc_heartbeat, 1);  // same value: not a heartbeat
  sm->tick(t0 + 10s + 500ms);
  EXPECT_EQ(reg(ir::error_code), static_cast<std::uint16_t>(ErrorCode::plc_watchdog));
  EXPECT_TRUE(st(status_bit::error));
  write(hr::plc_heartbeat, 2);
  EXPECT_EQ(reg(ir::error_code), 0);
  EXPECT_FALSE(st(status_bit::error));
  EXPECT_EQ(sm->counters().watchdog_trips, 1u);
}

TEST_F(PlcStateTest, StatusBoardErrorAndClearError) {
  make();
  status.set_error(ErrorCode::camera_lost, "gone");
  EXPECT_EQ(reg(ir::error_code), 3);
  EXPECT_TRUE(st(status_bit::error));
  control_word(bit(control_bit::clear_error));
  EXPECT_EQ(reg(ir::error_code), 0);
  EXPECT_STREQ(to_string(ErrorCode::camera_lost), "camera_lost");
}

TEST_F(PlcStateTest, AddressingAndValueRules) {
  make();
  std::array<std::uint16_t, 125> out{};
  EXPECT_EQ(sm->read_input(0, 122, out.data()), ex::none);
  EXPECT_EQ(sm->read_input(121, 1, out.data()), ex::none);
  EXPECT_EQ(sm->read_input(122, 20, out.data()), ex::none);             // the appended uncertainty block
  EXPECT_EQ(sm->read_input(kInputCount - 1, 1, out.data()), ex::none);  // the last target block's end
  EXPECT_EQ(sm->read_input(kInputCount - 1, 2, out.data()), ex::illegal_address);
  EXPECT_EQ(sm->read_input(kInputCount, 1, out.data()), ex::illegal_address);
  EXPECT_EQ(sm->read_input(122, 125, out.data()), ex::none);
  EXPECT_EQ(sm->read_input(334, 70, out.data()), ex::none);  // the appended base-frame block
  EXPECT_EQ(sm->read_input(334, 71, out.data()), ex::none);  // runs on into the base-frame target blocks
  EXPECT_EQ(sm->read_input(kBaseTargetBase + 3 * kBaseTargetStride, kBaseTargetStride, out.data()), ex::none);
  EXPECT_EQ(sm->read_input(kBaseTargetBase + 3 * kBaseTargetStride, kBaseTargetStride + 1, out.data()),
            ex::illegal_address);
  EXPECT_EQ(sm->read_input(kInputCount, 1, out.data()), ex::illegal_address);
  EXPECT_EQ(sm->read_holding(0, 10, out.data()), ex::none);
  EXPECT_EQ(sm->read_holding(25, 2, out.data()), ex::illegal_address);  // 10..25: the robot pose (issue #12)
  EXPECT_EQ(sm->read_holding(26, 1, out.data()), ex::illegal_address);
  EXPECT_EQ(sm->read_holding(999, 1, out.data()), ex::illegal_address);
  EXPECT_EQ(sm->read_holding(kMirrorBase + kInputCount - 1, 1, out.data()), ex::none);
  EXPECT_EQ(sm->read_holding(kMirrorBase + kInputCount - 1, 2, out.data()), ex::illegal_address);
  EXPECT_EQ(sm->read_holding(65535, 1, out.data()), ex::illegal_address);

  ASSERT_TRUE(frame());
  std::array<std::uint16_t, 122> mirror{};
  ASSERT_EQ(sm->read_holding(1000, 122, mirror.data()), ex::none);
  ASSERT_EQ(sm->read_input(0, 122, out.data()), ex::none);
  EXPECT_TRUE(std::equal(mirror.begin(), mirror.end(), out.begin()));

  const std::uint16_t v[3] = {7, 8, 9};
  EXPECT_EQ(sm->write_holding(24, std::span(v, 3)), ex::illegal_address);
  EXPECT_EQ(sm->write_holding(1000, std::span(v, 1)), ex::illegal_address);
  EXPECT_EQ(sm->write_holding(26, std::span(v, 1)), ex::illegal_address);
  ASSERT_EQ(sm->read_holding(24, 2, out.data()), ex::none);
  EXPECT_EQ(out[0], 0) << "a refused multi-write applies nothing";
  const std::uint16_t bad = 0x0040;
  EXPECT_EQ(sm->write_holding(hr::control, std::span(&bad, 1)), ex::illegal_value);
  EXPECT_EQ(sm->write_holding(7, std::span(v, 3)), ex::none);
  ASSERT_EQ(sm->read_holding(7, 3, out.data()), ex::none);
  EXPECT_EQ(out[0], 7);
  EXPECT_EQ(out[2], 9);
}

TEST_F(PlcStateTest, CdabWordOrderAndConfiguredPairs) {
  ModbusConfig c;
  c.float_word_order = FloatWordOrder::cdab;
  c.distance_pairs = {{0, 3}, {2, 1}};
  make(c);
  k = 3;  // next result: k = 4, four spheres, sphere 2 invalid
  ASSERT_TRUE(frame());
  const auto& b = sm->image();
  EXPECT_EQ(b[ir::word_order], 1);
  EXPECT_EQ(check_block(b.data(), FloatWordOrder::cdab), "");
  EXPECT_NE(check_block(b.data(), FloatWordOrder::abcd), "") << "the word order must matter";
  const Measurement m = synthetic_measurement(4);
  const double d03 = cv::norm(m.spheres[0].position_mm - m.spheres[3].position_mm);
  EXPECT_FLOAT_EQ(get_f32(&b[ir::distances], FloatWordOrder::cdab), static_cast<float>(d03));
  EXPECT_TRUE(std::isnan(get_f32(&b[ir::distances + 2], FloatWordOrder::cdab))) << "sphere 2 is invalid";
  EXPECT_EQ(b[ir::n_distances], 1);
  EXPECT_EQ(b[ir::valid_bits], 0b1011);
  // u32 stays high word first whatever the float order.
  EXPECT_EQ(b[ir::seq_begin], 0);
  EXPECT_EQ(b[ir::seq_begin + 1], 1);
}

// Issue #15: a stale result never looks fresh. Every state that stops new
// results clears result valid and sets result stale (bit 12).
TEST_F(PlcStateTest, OfflineIsLatchedAndMarksTheResultStale) {
  make();
  ASSERT_TRUE(frame());
  EXPECT_TRUE(st(status_bit::result_valid));
  EXPECT_FALSE(st(status_bit::result_stale));
  control_word(bit(control_bit::set_offline));
  EXPECT_FALSE(frame()) << "offline: frames are not measured";
  EXPECT_TRUE(st(status_bit::offline));
  EXPECT_TRUE(st(status_bit::result_stale));
  EXPECT_FALSE(st(status_bit::result_valid));
  // Latched: nothing but a write clears it, however long it lasts.
  sm->tick(t0 + std::chrono::hours(5));
  EXPECT_TRUE(control.offline());
  EXPECT_TRUE(st(status_bit::offline));
  EXPECT_FALSE(st(status_bit::result_valid));
  control_word(0);
  ASSERT_TRUE(frame());
  EXPECT_TRUE(st(status_bit::result_valid));
  EXPECT_FALSE(st(status_bit::result_stale));
}

TEST_F(PlcStateTest, ContinuousResultGoesStaleWhenNoNewOneComes) {
  ModbusConfig c;
  c.result_max_age_ms = 500;
  make(c);
  ASSERT_TRUE(frame());
  sm->tick(t0 + 400ms);
  EXPECT_TRUE(st(status_bit::result_valid));
  sm->tick(t0 + 600ms);  // the pipeline stalled: no result for longer than result_max_age_ms
  EXPECT_FALSE(st(status_bit::result_valid));
  EXPECT_TRUE(st(status_bit::result_stale));
  ASSERT_TRUE(frame());  // shown at t0 + 600 ms
  EXPECT_TRUE(st(status_bit::result_valid));
  status.camera_ok = false;  // the camera stopped (frame timeout): stale at once
  EXPECT_TRUE(st(status_bit::result_stale));
  EXPECT_FALSE(st(status_bit::result_valid));
  status.camera_ok = true;
  status.running = false;
  EXPECT_TRUE(st(status_bit::result_stale));
  EXPECT_FALSE(st(status_bit::result_valid));
}

TEST_F(PlcStateTest, TriggerModeShowsAnOldResultAsStaleUntilATriggerIsAnswered) {
  make();
  ASSERT_TRUE(frame());  // continuous result
  control_word(bit(control_bit::trigger_enable));
  EXPECT_TRUE(st(status_bit::result_stale)) << "it answers no trigger";
  EXPECT_FALSE(st(status_bit::result_valid));
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::trigger));
  ASSERT_TRUE(frame());
  EXPECT_FALSE(st(status_bit::result_stale));
  EXPECT_TRUE(st(status_bit::result_valid));
  // The answer stays valid however long the PLC takes to read it.
  sm->tick(t0 + std::chrono::minutes(10));
  EXPECT_TRUE(st(status_bit::result_valid));
}

TEST_F(PlcStateTest, BufferedResultsAreNotStaleWhileQueued) {
  ModbusConfig c;
  c.result_max_age_ms = 100;
  make(c);
  control_word(bit(control_bit::buffer_results));
  ASSERT_TRUE(frame());
  sm->tick(t0 + std::chrono::seconds(30));
  EXPECT_TRUE(st(status_bit::result_valid)) << "a queued result waits for its acknowledgement";
  EXPECT_FALSE(st(status_bit::result_stale));
}

TEST_F(PlcStateTest, OutputFailingBitFollowsTheStatusBoard) {
  make();
  EXPECT_FALSE(st(status_bit::output_failing));
  status.output_failing = true;
  EXPECT_TRUE(st(status_bit::output_failing));
}

}  // namespace

// Targets (issue #12): a target block per configured target, the pose only
// when valid, and the calibration scale alarm in the status word.
TEST_F(PlcStateTest, TargetBlocksAndTheScaleAlarm) {
  make();
  Measurement m = synthetic_measurement(1);
  TargetResult t;
  t.name = "plate";
  t.valid = true;
  t.spheres_matched = 4;
  t.spheres_used = 3;
  t.pose.rotation = {0, -1, 0, 1, 0, 0, 0, 0, 1};  // Rz(90 deg)
  t.pose.translation_mm = {10, -20, 450};
  for (int i = 0; i < 6; ++i) t.pose.covariance(i, i) = 0.01 * 0.01;
  t.rms_mm = 0.004;
  t.spheres.resize(4);
  t.spheres[0].used = t.spheres[1].used = t.spheres[3].used = true;
  t.spheres[2].outlier = true;
  t.running_scale_error_ppm = 1500;
  t.running_scale_sigma_ppm = 20;
  t.scale_alarm = true;
  TargetResult u;  // a second target, not in view
  u.name = "other";
  u.spheres.resize(3);
  m.targets = {t, u};
  auto r = store.publish(std::move(m));
  sm->on_result({r, gate.observe()});
  const auto& b = sm->image();
  const std::uint16_t* a = &b[kTargetBase];
  EXPECT_EQ(get_u32(a + ir::target::seq_begin), get_u32(&b[ir::seq_begin]));
  EXPECT_EQ(get_u32(a + ir::target::seq_end), get_u32(&b[ir::seq_begin]));
  EXPECT_EQ(a[ir::target::flags], bit(target_bit::valid) | bit(target_bit::in_view) | bit(target_bit::outlier) |
                                      bit(target_bit::scale_alarm) | bit(target_bit::configured));
  EXPECT_EQ(a[ir::target::matched], 4);
  EXPECT_EQ(a[ir::target::used], 3);
  EXPECT_EQ(a[ir::target::used_bits], 0b1011);
  const auto f = [&](const std::uint16_t* base, std::uint16_t off) {
    return get_f32(base + off, FloatWordOrder::abcd);
  };
  EXPECT_FLOAT_EQ(f(a, ir::target::position + 4), 450.0f);
  EXPECT_NEAR(f(a, ir::target::quaternion), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(f(a, ir::target::quaternion + 6), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(f(a, ir::target::euler_zyx), 90, 1e-4);
  EXPECT_NEAR(f(a, ir::target::sigma_position), 0.01, 1e-7);
  EXPECT_NEAR(f(a, ir::target::sigma_rotation), 0.01 * 180 / CV_PI, 1e-6);
  EXPECT_FLOAT_EQ(f(a, ir::target::scale_error), 1500.0f);
  const std::uint16_t* c = &b[kTargetBase + kTargetStride];
  EXPECT_EQ(c[ir::target::flags], bit(target_bit::configured));
  EXPECT_TRUE(std::isnan(f(c, ir::target::position)));
  EXPECT_TRUE(std::isnan(f(c, ir::target::scale_error)));
  const std::uint16_t* none = &b[kTargetBase + 2 * kTargetStride];
  EXPECT_EQ(none[ir::target::flags], 0);
  EXPECT_TRUE(st(status_bit::scale_alarm));
  std::vector<std::uint16_t> out(kTargetStride);
  EXPECT_EQ(sm->read_input(kTargetBase + 3 * kTargetStride, kTargetStride, out.data()), ex::none);
  EXPECT_NE(sm->read_input(kInputCount - 1, 2, out.data()), ex::none);
  EXPECT_EQ(sm->read_holding(kMirrorBase + kTargetBase, kTargetStride, out.data()), ex::none);
  EXPECT_EQ(out[ir::target::flags], a[ir::target::flags]);
  // No alarm on a result without one.
  sm->on_result({store.publish(synthetic_measurement(2)), gate.observe()});
  EXPECT_FALSE(st(status_bit::scale_alarm));
}

TEST_F(PlcStateTest, UncertaintyBlockFollowsV1WithItsOwnSequence) {
  make();
  k = 2;
  Measurement m = synthetic_measurement(++k);  // k = 3: three spheres
  ASSERT_GE(m.spheres.size(), 2u);
  m.spheres[0].valid = true;
  m.spheres[0].sigma_3d_mm = 0.0123;
  m.spheres[1].valid = false;
  m.spheres[1].sigma_3d_mm = 0.5;  // a rejected sphere's sigma is not served
  auto r = store.publish(std::move(m));
  sm->on_result({r, gate.observe()});
  const auto& b = sm->image();
  EXPECT_EQ(get_u32(&b[ir::sigma_seq_begin]), get_u32(&b[ir::seq_begin]));
  EXPECT_EQ(get_u32(&b[ir::sigma_seq_end]), get_u32(&b[ir::seq_end]));
  EXPECT_FLOAT_EQ(get_f32(&b[ir::sphere_sigma], FloatWordOrder::abcd), 0.0123f);
  EXPECT_TRUE(std::isnan(get_f32(&b[ir::sphere_sigma + 2], FloatWordOrder::abcd)));
  for (int i = 2; i < kMaxSpheres; ++i)
    EXPECT_TRUE(std::isnan(get_f32(&b[ir::sphere_sigma + 2 * i], FloatWordOrder::abcd)));
  std::array<std::uint16_t, 20> ext{};
  ASSERT_EQ(sm->read_input(ir::sigma_seq_begin, 20, ext.data()), ex::none);
  EXPECT_EQ(ext[2], b[ir::sphere_sigma]);
}

// The base-frame block (issue #12): NaN and flag 0 without registration, the
// base positions and their 3D sigma with it, bracketed by its own sequence.
TEST_F(PlcStateTest, BaseFrameBlockServesRegisteredPositions) {
  make();
  k = 2;
  Measurement m = synthetic_measurement(++k);
  ASSERT_GE(m.spheres.size(), 2u);
  {
    auto r = store.publish(Measurement(m));
    sm->on_result({r, gate.observe()});
    const auto& b = sm->image();
    EXPECT_EQ(b[ir::base_flags], 0);
    for (int i = 0; i < kMaxSpheres * 4; ++i)
      EXPECT_TRUE(std::isnan(get_f32(&b[ir::base_spheres + 2 * i], FloatWordOrder::abcd))) << i;
  }
  m.base_frame = true;
  m.spheres[0].valid = true;
  m.spheres[0].position_base_mm = {1200.5, -30.25, 845.0};
  m.spheres[0].sigma_base_3d_mm = 0.071;
  m.spheres[1].valid = false;
  m.spheres[1].position_base_mm = {1, 2, 3};  // a rejected sphere is not served
  auto r = store.publish(std::move(m));
  sm->on_result({r, gate.observe()});
  const auto& b = sm->image();
  EXPECT_EQ(b[ir::base_flags], 1);
  EXPECT_EQ(get_u32(&b[ir::base_seq_begin]), get_u32(&b[ir::seq_begin]));
  EXPECT_EQ(get_u32(&b[ir::base_seq_end]), get_u32(&b[ir::seq_end]));
  EXPECT_FLOAT_EQ(get_f32(&b[ir::base_spheres], FloatWordOrder::abcd), 1200.5f);
  EXPECT_FLOAT_EQ(get_f32(&b[ir::base_spheres + 2], FloatWordOrder::abcd), -30.25f);
  EXPECT_FLOAT_EQ(get_f32(&b[ir::base_spheres + 4], FloatWordOrder::abcd), 845.0f);
  EXPECT_FLOAT_EQ(get_f32(&b[ir::base_spheres + 6], FloatWordOrder::abcd), 0.071f);
  EXPECT_TRUE(std::isnan(get_f32(&b[ir::base_spheres + ir::kBaseStride], FloatWordOrder::abcd)));
}

// The base-frame target blocks (issue #12): valid only for a valid pose with
// a registration loaded; NaN otherwise; bracketed by the result's sequence.
TEST_F(PlcStateTest, BaseFrameTargetBlocksValidOnlyWithPoseAndRegistration) {
  make();
  namespace bt = ir::base_target;
  const auto f = [](const std::uint16_t* base, std::uint16_t off) { return get_f32(base + off, FloatWordOrder::abcd); };
  TargetResult t;
  t.name = "plate";
  t.valid = true;
  t.spheres_matched = t.spheres_used = 3;
  t.spheres.resize(3);
  t.pose.translation_mm = {10, -20, 450};
  TargetResult u;  // not in view
  u.name = "other";
  u.spheres.resize(3);
  Measurement m = synthetic_measurement(1);
  m.targets = {t, u};
  {  // no registration: configured, nothing served
    sm->on_result({store.publish(Measurement(m)), gate.observe()});
    const std::uint16_t* a = &sm->image()[kBaseTargetBase];
    EXPECT_EQ(a[bt::flags], bit(base_target_bit::configured));
    for (std::uint16_t reg = bt::position; reg < bt::reserved_end; reg += 2) EXPECT_TRUE(std::isnan(f(a, reg))) << reg;
    EXPECT_EQ(get_u32(a + bt::seq_begin), get_u32(&sm->image()[ir::seq_begin]));
  }
  m.base_frame = true;
  m.targets[0].base_valid = true;
  TargetPose& p = m.targets[0].pose_base;
  p.rotation = {0, -1, 0, 1, 0, 0, 0, 0, 1};  // Rz(90 deg)
  p.translation_mm = {1250.5, -120.25, 880};
  for (int i = 0; i < 6; ++i) p.covariance(i, i) = i < 3 ? std::pow(0.02 * CV_PI / 180, 2) : 0.05 * 0.05;
  m.targets[1].base_valid = true;  // a target without a valid pose is never served, whatever the flag says
  sm->on_result({store.publish(std::move(m)), gate.observe()});
  const auto& b = sm->image();
  const std::uint16_t* a = &b[kBaseTargetBase];
  EXPECT_EQ(a[bt::flags],
            bit(base_target_bit::valid) | bit(base_target_bit::registered) | bit(base_target_bit::configured));
  EXPECT_EQ(get_u32(a + bt::seq_begin), get_u32(&b[ir::seq_begin]));
  EXPECT_EQ(get_u32(a + bt::seq_end), get_u32(&b[ir::seq_begin]));
  EXPECT_FLOAT_EQ(f(a, bt::position), 1250.5f);
  EXPECT_FLOAT_EQ(f(a, bt::position + 4), 880.0f);
  EXPECT_NEAR(f(a, bt::quaternion), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(f(a, bt::quaternion + 6), std::sqrt(0.5), 1e-6);
  EXPECT_NEAR(f(a, bt::euler_zyx), 90, 1e-4);
  EXPECT_NEAR(f(a, bt::sigma_position + 2), 0.05, 1e-7);
  EXPECT_NEAR(f(a, bt::sigma_rotation + 4), 0.02, 1e-6);
  EXPECT_EQ(a[bt::reserved], 0);
  // The camera-frame block of the same target is untouched by the base frame.
  EXPECT_FLOAT_EQ(f(&b[kTargetBase], ir::target::position + 4), 450.0f);
  const std::uint16_t* c = &b[kBaseTargetBase + kBaseTargetStride];
  EXPECT_EQ(c[bt::flags], bit(base_target_bit::registered) | bit(base_target_bit::configured));
  EXPECT_TRUE(std::isnan(f(c, bt::position)));
  const std::uint16_t* none = &b[kBaseTargetBase + 2 * kBaseTargetStride];
  EXPECT_EQ(none[bt::flags], 0);
  // One read covers a block, also through the mirror; the last block ends the map.
  std::vector<std::uint16_t> out(kBaseTargetStride);
  EXPECT_EQ(sm->read_input(kBaseTargetBase + 3 * kBaseTargetStride, kBaseTargetStride, out.data()), ex::none);
  EXPECT_EQ(kBaseTargetBase + 4 * kBaseTargetStride, kInputCount);
  EXPECT_EQ(sm->read_holding(kMirrorBase + kBaseTargetBase, kBaseTargetStride, out.data()), ex::none);
  EXPECT_EQ(out[bt::flags], a[bt::flags]);
}

// Live registration capture: the pose in holding 10..25 is latched at the
// trigger, handed to the recorder with the result that answers the trigger,
// and input 145 shows the recorded index with that result.
TEST_F(PlcStateTest, RobotPoseIsRecordedWithTheResultThatAnswersItsTrigger) {
  make();
  std::vector<std::pair<RobotPoseSample, std::uint64_t>> got;
  sm->set_pose_recorder([&](const RobotPoseSample& p, const PublishedResult& r) {
    got.emplace_back(p, r.result_seq);
    return true;
  });
  control_word(bit(control_bit::trigger_enable));
  // Pose 7, KUKA: X Y Z A B C as float32 (ABCD), written in one FC16 with the index and convention.
  std::array<std::uint16_t, 16> w{};
  w[0] = 7;
  w[1] = 1;
  const float vals[6] = {1250.5f, -120.25f, 880.0f, 175.0f, -12.5f, 178.0f};
  for (int j = 0; j < 6; ++j) put_f32(&w[2 + 2 * j], vals[j], FloatWordOrder::abcd);
  ASSERT_EQ(sm->write_holding(hr::pose_index, w), ex::none);
  EXPECT_FALSE(frame()) << "trigger mode: nothing measured, nothing recorded";
  EXPECT_TRUE(got.empty());
  control_word(bit(control_bit::trigger_enable) | bit(control_bit::trigger));
  ASSERT_TRUE(frame());  // the measurement thread consumes the trigger and publishes its answer
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].first.index, 7);
  EXPECT_EQ(got[0].first.convention, 1);
  for (int j = 0; j < 6; ++j)
    EXPECT_FLOAT_EQ(static_cast<float>(got[0].first.values[static_cast<std::size_t>(j)]), vals[j]);
  EXPECT_EQ(reg(ir::base_recorded_pose), 7);
  EXPECT_EQ(get_u32(&sm->image()[ir::seq_begin]), static_cast<std::uint32_t>(got[0].second));
  // Back to continuous mode: results without a trigger record nothing and show 0.
  control_word(0);
  ASSERT_TRUE(frame());
  EXPECT_EQ(got.size(), 1u);
  EXPECT_EQ(reg(ir::base_recorded_pose), 0);
}
