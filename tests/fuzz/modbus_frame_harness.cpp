#include "modbus_frame_harness.hpp"

#include <spdlog/spdlog.h>

#include <span>
#include <vector>

#include "modbus/mbap.hpp"
#include "modbus/plc_state.hpp"

namespace sphered::fuzz {

using namespace sphered::modbus;

namespace {

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

std::string check_reply(std::span<const std::uint8_t> req, std::span<const std::uint8_t> rep) {
  if (rep.size() < kMbapHeaderSize + 2) return "reply shorter than header + 2";
  if (rep.size() > kMaxFrameSize) return "reply longer than 260 bytes";
  if (be16(rep.data()) != be16(req.data())) return "transaction id not echoed";
  if (be16(rep.data() + 2) != 0) return "reply protocol id not 0";
  if (be16(rep.data() + 4) != rep.size() - 6) return "reply MBAP length wrong";
  if (rep[6] != req[6]) return "unit id not echoed";
  const std::uint8_t f = req[7] & 0x7F;
  if (rep[7] == (f | 0x80)) {
    if (rep.size() != 9) return "exception reply size";
    const std::uint8_t e = rep[8];
    if (e != ex::illegal_function && e != ex::illegal_address && e != ex::illegal_value && e != ex::gateway_target)
      return "unexpected exception code";
    return {};
  }
  if (rep[7] != req[7]) return "function code not echoed";
  if ((f == fc::read_holding || f == fc::read_input) && rep[8] != rep.size() - 9) return "read byte count wrong";
  return {};
}

}  // namespace

std::string run_modbus_frames(const std::uint8_t* data, std::size_t size) {
  static const bool quiet = [] {
    spdlog::set_level(spdlog::level::off);
    return true;
  }();
  (void)quiet;
  if (size == 0) return {};
  const std::uint8_t mode = data[0];
  ModbusConfig cfg;
  cfg.result_queue_depth = 8;
  cfg.plc_watchdog_ms = 100;
  cfg.float_word_order = (mode & 4) ? FloatWordOrder::cdab : FloatWordOrder::abcd;
  StatusBoard board;
  board.running = true;
  board.camera_ok = true;
  MeasurementControl control;
  TriggerGate gate(control);
  SteadyTime t{};
  PlcStateMachine sm(cfg, board, control, gate, t);
  RequestPolicy policy;
  policy.may_write = mode & 1;
  policy.unit_id = (mode & 2) ? 1 : -1;

  std::span<const std::uint8_t> in(data + 1, size - 1);
  std::vector<std::uint8_t> out;
  std::uint64_t seq = 0;
  while (!in.empty()) {
    const FrameScan s = scan_frame(in);
    if (s.status == ScanStatus::need_more) break;
    if (s.status != ScanStatus::frame) return {};  // connection closed: fine
    if (s.size < kMbapHeaderSize + 1 || s.size > kMaxFrameSize || s.size > in.size())
      return "scan_frame size out of range";
    const auto frame = in.first(s.size);
    out.clear();
    const HandleOutcome r = handle_frame(frame, sm, policy, out);
    if (r.close) {
      if (!out.empty()) return "closing outcome wrote a reply";
      return {};
    }
    if (std::string e = check_reply(frame, out); !e.empty()) return e;
    in = in.subspan(s.size);

    // Between requests, the measurement thread acts: one frame, as the
    // runtime would (trigger decisions included), and time advances.
    const auto d = control.on_frame();
    if (d.measure) {
      auto r2 = std::make_shared<PublishedResult>();
      r2->result_seq = ++seq;
      r2->measurement.frame.source_frame_id = seq;
      r2->measurement.trigger_tag = d.tag;
      r2->measurement.status = (seq % 3) ? MeasureStatus::ok : MeasureStatus::no_sphere;
      for (std::uint64_t i = 0; i < seq % 10; ++i) {
        SphereResult sp;
        sp.valid = (i % 4) != 3;
        sp.position_mm = cv::Vec3d(static_cast<double>(i), 1.0, 500.0);
        r2->measurement.spheres.push_back(sp);
      }
      sm.on_result({r2, gate.observe()});
    }
    t += std::chrono::milliseconds(37);
    sm.tick(t);
    const RegisterBlock& b = sm.image();
    if (b[ir::magic] != kMagic) return "magic overwritten";
    if (get_u32(&b[ir::seq_begin]) != get_u32(&b[ir::seq_end])) return "seq begin != seq end";
    if (sm.queued() > static_cast<std::size_t>(cfg.result_queue_depth)) return "queue over depth";
  }
  return {};
}

}  // namespace sphered::fuzz
