#include "modbus/register_map.hpp"

#include <array>
#include <sstream>


namespace sphered {

// to_string(ErrorCode) lives in src/runtime/status.cpp; error_code_table()
// below documents the same names and is checked against it by the tests.

namespace modbus {

const char* to_string(RegType t) { return enum_name(kRegTypeNames, t); }

namespace {

constexpr std::array kInput{
    RegisterEntry{ir::magic, 1, RegType::u16, "magic 0x5350 (\"SP\")"},
    RegisterEntry{ir::map_version, 1, RegType::u16, "register map version (1)"},
    RegisterEntry{ir::status, 1, RegType::bits, "status bits (table below)"},
    RegisterEntry{ir::error_code, 1, RegType::u16, "error code (table below; 0 = none)"},
    RegisterEntry{ir::heartbeat, 2, RegType::u32, "heartbeat counter, +1 per second since start"},
    RegisterEntry{ir::seq_begin, 2, RegType::u32, "result sequence number (seq begin)"},
    RegisterEntry{ir::frame_counter, 2, RegType::u32, "camera frame id of the frame this result came from"},
    RegisterEntry{ir::timestamp_us, 4, RegType::u64, "frame timestamp, µs since the Unix epoch"},
    RegisterEntry{ir::latency_us, 2, RegType::u32, "latency frame arrival → result published, µs"},
    RegisterEntry{ir::n_spheres, 1, RegType::u16, "number of spheres found N (may exceed 8; 8 are served)"},
    RegisterEntry{ir::n_distances, 1, RegType::u16, "number of valid distance slots M"},
    RegisterEntry{ir::valid_bits, 1, RegType::bits, "bit i: sphere slot i holds a valid sphere"},
    RegisterEntry{ir::word_order, 1, RegType::u16, "float word order in use: 0 = ABCD (high word first), 1 = CDAB"},
    RegisterEntry{ir::spheres, kMaxSpheres * ir::kSphereStride, RegType::f32,
                  "8 spheres × {x mm, y mm, z mm, fit rms px}: sphere i at 20 + 8·i (camera frame)"},
    RegisterEntry{ir::distances, kMaxDistances * 2, RegType::f32,
                  "8 distances in mm, slot j at 84 + 2·j, for the configured pairs (default 0-1, 1-2, …, 6-7)"},
    RegisterEntry{ir::trigger_tag, 1, RegType::u16,
                  "trigger tag echoed from holding 1 for the trigger this result answers (0 in continuous mode)"},
    RegisterEntry{ir::reserved, ir::reserved_end - ir::reserved + 1, RegType::u16, "reserved (target pose, later), read 0"},
    RegisterEntry{ir::seq_end, 2, RegType::u32, "result sequence number again (seq end)"},
};

constexpr std::array kHolding{
    RegisterEntry{hr::control, 1, RegType::bits, "control bits (table below), read/write"},
    RegisterEntry{hr::trigger_tag, 1, RegType::u16, "trigger tag, latched on the trigger's rising edge, read/write"},
    RegisterEntry{hr::plc_heartbeat, 1, RegType::u16, "PLC heartbeat: change it more often than modbus.plc_watchdog_ms"},
    RegisterEntry{3, 7, RegType::u16, "reserved: written values are kept and read back, no effect"},
    RegisterEntry{kMirrorBase, kBlockSize, RegType::u16, "read-only mirror of input registers 0–121 (FC03 only)"},
};

constexpr std::array kStatus{
    BitEntry{status_bit::running, "running", "the measurement pipeline runs"},
    BitEntry{status_bit::camera_ok, "camera ok", "the camera delivers frames"},
    BitEntry{status_bit::calibration_valid, "calibration valid", "a camera calibration is loaded"},
    BitEntry{status_bit::result_valid, "result valid",
             "the registers hold a measured result (status ok) that is current: cleared while a trigger is being "
             "answered and, in buffered mode, once the shown result is acknowledged and the queue is empty"},
    BitEntry{status_bit::busy, "busy", "a trigger was accepted and its result is not published yet"},
    BitEntry{status_bit::trigger_ready, "trigger ready",
             "trigger mode on, not busy, trigger ack low, online, camera ok and (buffered mode) queue not full"},
    BitEntry{status_bit::trigger_ack, "trigger ack", "the trigger's rising edge was accepted; drops when the PLC drops the trigger"},
    BitEntry{status_bit::error, "error", "error code (register 3) is not 0"},
    BitEntry{status_bit::inspection_completed, "inspection completed", "toggles each time a new result is shown"},
    BitEntry{status_bit::heartbeat, "heartbeat", "toggles every second (bit 0 of the heartbeat counter)"},
    BitEntry{status_bit::results_overrun, "results overrun",
             "buffered mode: a result was dropped because the queue was full (latched until clear error)"},
    BitEntry{status_bit::offline, "offline", "the PLC set offline: frames are not measured"},
};

constexpr std::array kControl{
    BitEntry{control_bit::trigger_enable, "trigger enable", "set: measure only on trigger; clear: continuous"},
    BitEntry{control_bit::trigger, "trigger", "rising edge = one measurement (accepted only while trigger ready)"},
    BitEntry{control_bit::result_ack, "result ack", "rising edge: buffered mode shows the next queued result"},
    BitEntry{control_bit::clear_error, "clear error",
             "rising edge: clears the error code, the PLC watchdog error and results overrun"},
    BitEntry{control_bit::set_offline, "set offline", "set: stop measuring (status bit offline)"},
    BitEntry{control_bit::buffer_results, "buffer results enable",
             "set: results queue (modbus.result_queue_depth) and each stays until acknowledged"},
};

constexpr std::array kErrors{
    ErrorEntry{0, "none", "no error"},
    ErrorEntry{1, "no_sphere", "the last measured frame had no sphere"},
    ErrorEntry{2, "fewer_spheres", "fewer valid spheres than sphere.expected_count"},
    ErrorEntry{3, "camera_lost", "camera control lost or device gone; reconnecting"},
    ErrorEntry{4, "frame_timeout", "no frame within camera.frame_timeout_ms"},
    ErrorEntry{5, "fit_rejected", "a sphere was found but failed the plausibility checks"},
    ErrorEntry{6, "frame_corrupt", "the last frame was incomplete or corrupt"},
    ErrorEntry{7, "plc_watchdog", "the PLC heartbeat (holding 2) stopped changing for modbus.plc_watchdog_ms"},
    ErrorEntry{8, "internal", "unexpected failure on the frame path (a bug; see the log)"},
};

std::string range(std::uint16_t first, std::uint16_t count, unsigned base) {
  std::ostringstream o;
  if (count == 1) {
    o << first << " | " << base + first + 1u;
  } else {
    o << first << "–" << first + count - 1 << " | " << base + first + 1u << "–" << base + first + count;
  }
  return o.str();
}

void bit_table(std::ostringstream& o, std::span<const BitEntry> t) {
  o << "| bit | name | meaning |\n|---|---|---|\n";
  for (const auto& b : t) o << "| " << b.bit << " | " << b.name << " | " << b.meaning << " |\n";
}

}  // namespace

std::span<const RegisterEntry> input_register_table() { return kInput; }
std::span<const RegisterEntry> holding_register_table() { return kHolding; }
std::span<const BitEntry> status_bit_table() { return kStatus; }
std::span<const BitEntry> control_bit_table() { return kControl; }
std::span<const ErrorEntry> error_code_table() { return kErrors; }

std::string register_map_markdown() {
  std::ostringstream o;
  o << "### Input registers (FC04, read-only; mirrored at holding 1000–1121 for FC03)\n\n"
    << "| PDU address | name | type | content |\n|---|---|---|---|\n";
  for (const auto& e : kInput) o << "| " << range(e.first, e.count, 30000) << " | " << to_string(e.type) << " | " << e.content << " |\n";
  o << "\n### Holding registers (FC03; 0–9 also FC06/FC16)\n\n"
    << "| PDU address | name | type | content |\n|---|---|---|---|\n";
  for (const auto& e : kHolding) o << "| " << range(e.first, e.count, 40000) << " | " << to_string(e.type) << " | " << e.content << " |\n";
  o << "\n### Status bits (input register 2)\n\n";
  bit_table(o, kStatus);
  o << "\n### Control bits (holding register 0; bits 6–15 must be 0, else exception 03)\n\n";
  bit_table(o, kControl);
  o << "\n### Error codes (input register 3)\n\n| code | name | meaning |\n|---|---|---|\n";
  for (const auto& e : kErrors) o << "| " << e.code << " | " << e.name << " | " << e.meaning << " |\n";
  return o.str();
}

}  // namespace modbus
}  // namespace sphered
