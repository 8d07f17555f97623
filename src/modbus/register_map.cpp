#include "modbus/register_map.hpp"

#include <array>
#include <cstdio>
#include <sstream>
#include <vector>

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
    RegisterEntry{ir::spheres, kMaxSpheres* ir::kSphereStride, RegType::f32,
                  "8 spheres × {x mm, y mm, z mm, fit rms px}: sphere i at 20 + 8·i (camera frame)"},
    RegisterEntry{ir::distances, kMaxDistances * 2, RegType::f32,
                  "8 distances in mm, slot j at 84 + 2·j, for the configured pairs (default 0-1, 1-2, …, 6-7)"},
    RegisterEntry{ir::trigger_tag, 1, RegType::u16,
                  "trigger tag echoed from holding 1 for the trigger this result answers (0 in continuous mode)"},
    RegisterEntry{ir::reserved, ir::reserved_end - ir::reserved + 1, RegType::u16,
                  "reserved, read 0 (target poses: the target blocks from 142)"},
    RegisterEntry{ir::seq_end, 2, RegType::u32, "result sequence number again (seq end)"},
    RegisterEntry{ir::sigma_seq_begin, 2, RegType::u32,
                  "result sequence number (seq begin of the uncertainty block 122–141, = 6–7 of the same result)"},
    RegisterEntry{ir::sphere_sigma, kMaxSpheres * 2, RegType::f32,
                  "8 × 3D 1σ of sphere i's centre, mm, at 124 + 2·i (valid spheres; NaN otherwise)"},
    RegisterEntry{ir::sigma_seq_end, 2, RegType::u32, "result sequence number again (seq end of 122–141)"},
    RegisterEntry{kTargetBase, kMaxTargets* kTargetStride, RegType::u16,
                  "4 target blocks of 48 registers, target t (config order) at 142 + 48·t (table below)"},
    RegisterEntry{ir::base_seq_begin, 2, RegType::u32,
                  "result sequence number (seq begin of the robot base frame block 334–403, = 6–7 of the same result)"},
    RegisterEntry{ir::base_flags, 1, RegType::bits,
                  "bit 0: `registration:` configured, the base-frame values below are served (else all NaN)"},
    RegisterEntry{ir::base_recorded_pose, 1, RegType::u16,
                  "robot pose index (holding 10) recorded with this result for the registration, 0 = not recorded"},
    RegisterEntry{ir::base_spheres, kMaxSpheres* ir::kBaseStride, RegType::f32,
                  "8 spheres × {x mm, y mm, z mm, 3D 1σ mm} in the robot base frame: sphere i at 338 + 8·i "
                  "(valid spheres; NaN otherwise; docs/registration.md)"},
    RegisterEntry{ir::base_seq_end, 2, RegType::u32, "result sequence number again (seq end of 334–403)"},
    RegisterEntry{kBaseTargetBase, kMaxTargets* kBaseTargetStride, RegType::u16,
                  "4 base-frame target blocks of 40 registers: target t's pose in the robot base frame at 404 + 40·t "
                  "(table below; docs/registration.md)"},
};

constexpr std::array kTarget{
    RegisterEntry{ir::target::seq_begin, 2, RegType::u32, "result sequence number (= 6–7 of the same result)"},
    RegisterEntry{ir::target::flags, 1, RegType::bits, "target flags (table below)"},
    RegisterEntry{ir::target::matched, 1, RegType::u16, "spheres matched by their distances"},
    RegisterEntry{ir::target::used, 1, RegType::u16, "spheres in the pose"},
    RegisterEntry{ir::target::used_bits, 1, RegType::bits, "bit k: the target's sphere k is in the pose"},
    RegisterEntry{ir::target::position, 6, RegType::f32, "x, y, z of the target origin, mm (camera frame)"},
    RegisterEntry{ir::target::quaternion, 8, RegType::f32, "rotation target → camera as a quaternion w, x, y, z"},
    RegisterEntry{ir::target::euler_zyx, 6, RegType::f32, "the same as Euler angles rz, ry, rx, deg (R = Rz·Ry·Rx)"},
    RegisterEntry{ir::target::rms, 2, RegType::f32, "RMS residual of the spheres in the pose, mm"},
    RegisterEntry{ir::target::sigma_position, 6, RegType::f32, "1σ of x, y, z, mm"},
    RegisterEntry{ir::target::sigma_rotation, 6, RegType::f32, "1σ of the rotation about the camera's x, y, z, deg"},
    RegisterEntry{ir::target::scale_error, 2, RegType::f32, "running scale error of the measured distances, ppm"},
    RegisterEntry{ir::target::scale_sigma, 2, RegType::f32, "its 1σ, ppm"},
    RegisterEntry{ir::target::reserved, 2, RegType::u16, "reserved, read 0"},
    RegisterEntry{ir::target::seq_end, 2, RegType::u32, "result sequence number again (seq end of the block)"},
};

constexpr std::array kTargetBits{
    BitEntry{target_bit::valid, "valid", "the pose (and its σ) is valid; pose registers are NaN otherwise"},
    BitEntry{target_bit::in_view, "in view", "at least 2 of the target's spheres matched"},
    BitEntry{target_bit::outlier, "sphere left out", "a matched sphere was left out of the pose: moved or damaged"},
    BitEntry{target_bit::scale_alarm, "scale alarm", "running scale error above targets[].max_scale_error_ppm"},
    BitEntry{target_bit::configured, "configured", "a target is configured for this block"},
};

namespace bt = ir::base_target;
constexpr std::array kBaseTarget{
    RegisterEntry{bt::seq_begin, 2, RegType::u32, "result sequence number (= 6–7 of the same result)"},
    RegisterEntry{bt::flags, 1, RegType::bits, "base-frame target flags (table below)"},
    RegisterEntry{bt::reserved, 1, RegType::u16, "reserved, read 0"},
    RegisterEntry{bt::position, 6, RegType::f32, "x, y, z of the target origin, mm (robot base frame)"},
    RegisterEntry{bt::quaternion, 8, RegType::f32, "rotation target → robot base as a quaternion w, x, y, z"},
    RegisterEntry{bt::euler_zyx, 6, RegType::f32,
                  "the same as Euler angles rz, ry, rx, deg (R = Rz·Ry·Rx; KUKA A, B, C)"},
    RegisterEntry{bt::sigma_position, 6, RegType::f32,
                  "1σ of x, y, z, mm: the pose's and the registration's uncertainty together"},
    RegisterEntry{bt::sigma_rotation, 6, RegType::f32, "1σ of the rotation about the base's x, y, z, deg (the same)"},
    RegisterEntry{bt::reserved_end, 2, RegType::u16, "reserved, read 0"},
    RegisterEntry{bt::seq_end, 2, RegType::u32, "result sequence number again (seq end of the block)"},
};

constexpr std::array kBaseTargetBits{
    BitEntry{base_target_bit::valid, "valid",
             "the base-frame pose (and its σ) is served: the target's pose is valid (target flags bit 0) and a "
             "`registration:` is loaded; pose registers are NaN otherwise"},
    BitEntry{base_target_bit::registered, "registered", "a `registration:` is configured (input 336 bit 0)"},
    BitEntry{base_target_bit::configured, "configured", "a target is configured for this block"},
};

constexpr std::array kHolding{
    RegisterEntry{hr::control, 1, RegType::bits, "control bits (table below), read/write"},
    RegisterEntry{hr::trigger_tag, 1, RegType::u16, "trigger tag, latched on the trigger's rising edge, read/write"},
    RegisterEntry{hr::plc_heartbeat, 1, RegType::u16,
                  "PLC heartbeat: change it more often than modbus.plc_watchdog_ms"},
    RegisterEntry{3, 7, RegType::u16, "reserved: written values are kept and read back, no effect"},
    RegisterEntry{hr::pose_index, 1, RegType::u16,
                  "robot pose index for live registration capture, latched at the trigger (0 = do not record)"},
    RegisterEntry{hr::pose_convention, 1, RegType::u16, "pose convention: 1 kuka, 2 abb, 3 fanuc, 4 ur"},
    RegisterEntry{hr::pose_values, 2 * hr::kPoseValues, RegType::f32,
                  "7 flange pose values in the convention's column order and units (docs/registration.md); "
                  "6 used except abb"},
    RegisterEntry{kMirrorBase, kInputCount, RegType::u16, "read-only mirror of input registers 0–563 (FC03 only)"},
};

constexpr std::array kStatus{
    BitEntry{status_bit::running, "running", "the measurement pipeline runs"},
    BitEntry{status_bit::camera_ok, "camera ok", "the camera delivers frames"},
    BitEntry{status_bit::calibration_valid, "calibration valid", "a camera calibration is loaded"},
    BitEntry{status_bit::result_valid, "result valid",
             "the registers hold a measured result (status ok) that is current: cleared while a trigger is being "
             "answered, whenever result stale (bit 12) is set and, in buffered mode, once the shown result is "
             "acknowledged and the queue is empty"},
    BitEntry{status_bit::busy, "busy", "a trigger was accepted and its result is not published yet"},
    BitEntry{status_bit::trigger_ready, "trigger ready",
             "trigger mode on, not busy, trigger ack low, online, camera ok and (buffered mode) queue not full"},
    BitEntry{status_bit::trigger_ack, "trigger ack",
             "the trigger's rising edge was accepted; drops when the PLC drops the trigger"},
    BitEntry{status_bit::error, "error", "error code (register 3) is not 0"},
    BitEntry{status_bit::inspection_completed, "inspection completed", "toggles each time a new result is shown"},
    BitEntry{status_bit::heartbeat, "heartbeat", "toggles every second (bit 0 of the heartbeat counter)"},
    BitEntry{status_bit::results_overrun, "results overrun",
             "buffered mode: a result was dropped because the queue was full (latched until clear error)"},
    BitEntry{status_bit::offline, "offline",
             "the PLC set offline: frames are not measured (latched until the PLC clears control bit 4)"},
    BitEntry{status_bit::result_stale, "result stale",
             "the registers hold an old result: offline, pipeline not running, or (continuous mode) camera not ok or "
             "no new result for modbus.result_max_age_ms, or (trigger mode) the result does not answer the last "
             "accepted trigger; not in buffered mode, where queued results stay until acknowledged"},
    BitEntry{status_bit::output_failing, "output failing",
             "the last JSON Lines write (output.jsonl) failed: full disk or closed pipe; lines are lost and counted "
             "(output_write_errors in the log)"},
    BitEntry{status_bit::scale_alarm, "calibration scale alarm",
             "a target's running scale error exceeds its targets[].max_scale_error_ppm: the calibration drifted"},
};

constexpr std::array kControl{
    BitEntry{control_bit::trigger_enable, "trigger enable", "set: measure only on trigger; clear: continuous"},
    BitEntry{control_bit::trigger, "trigger", "rising edge = one measurement (accepted only while trigger ready)"},
    BitEntry{control_bit::result_ack, "result ack", "rising edge: buffered mode shows the next queued result"},
    BitEntry{control_bit::clear_error, "clear error",
             "rising edge: clears the error code, the PLC watchdog error and results overrun"},
    BitEntry{control_bit::set_offline, "set offline",
             "set: stop measuring (status bits offline and result stale); latched: stays set after the writing client "
             "disconnects, until a client clears it or sphered restarts"},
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
std::span<const RegisterEntry> target_block_table() { return kTarget; }
std::span<const BitEntry> target_bit_table() { return kTargetBits; }
std::span<const RegisterEntry> base_target_block_table() { return kBaseTarget; }
std::span<const BitEntry> base_target_bit_table() { return kBaseTargetBits; }

std::string register_map_markdown() {
  std::ostringstream o;
  o << "### Input registers (FC04, read-only; mirrored at holding " << kMirrorBase << "–"
    << kMirrorBase + kInputCount - 1 << " for FC03)\n\n"
    << "| PDU address | name | type | content |\n|---|---|---|---|\n";
  for (const auto& e : kInput)
    o << "| " << range(e.first, e.count, 30000) << " | " << to_string(e.type) << " | " << e.content << " |\n";
  o << "\n### Holding registers (FC03; 0–25 also FC06/FC16)\n\n"
    << "| PDU address | name | type | content |\n|---|---|---|---|\n";
  for (const auto& e : kHolding)
    o << "| " << range(e.first, e.count, 40000) << " | " << to_string(e.type) << " | " << e.content << " |\n";
  o << "\n### Status bits (input register 2)\n\n";
  bit_table(o, kStatus);
  o << "\n### Control bits (holding register 0; bits 6–15 must be 0, else exception 03)\n\n";
  bit_table(o, kControl);
  o << "\n### Error codes (input register 3)\n\n| code | name | meaning |\n|---|---|---|\n";
  for (const auto& e : kErrors) o << "| " << e.code << " | " << e.name << " | " << e.meaning << " |\n";
  o << "\n### Target block (48 registers per target, target t at input register 142 + 48·t)\n\n"
    << "| offset | type | content |\n|---|---|---|\n";
  for (const auto& e : kTarget) {
    o << "| " << e.first;
    if (e.count > 1) o << "–" << e.first + e.count - 1;
    o << " | " << to_string(e.type) << " | " << e.content << " |\n";
  }
  o << "\n### Target flags (offset 2 of a target block)\n\n";
  bit_table(o, kTargetBits);
  o << "\n### Base-frame target block (" << kBaseTargetStride << " registers per target, target t at input register "
    << kBaseTargetBase << " + " << kBaseTargetStride << "·t)\n\n"
    << "| offset | type | content |\n|---|---|---|\n";
  for (const auto& e : kBaseTarget) {
    o << "| " << e.first;
    if (e.count > 1) o << "–" << e.first + e.count - 1;
    o << " | " << to_string(e.type) << " | " << e.content << " |\n";
  }
  o << "\n### Base-frame target flags (offset 2 of a base-frame target block)\n\n";
  bit_table(o, kBaseTargetBits);
  return o.str();
}

namespace {

struct Tag {
  const char* area;
  std::uint16_t address;
  std::uint16_t count;
  unsigned modicon;
  std::string type;
  int bit = -1;
  int value = -1;
  std::string tag, description;
};

std::string snake(const char* name) {
  std::string s;
  for (const char* p = name; *p; ++p) s += *p == ' ' ? '_' : *p;
  return s;
}

// Tag names of the scalar rows (the table's content column is prose).
const char* input_tag(std::uint16_t first) {
  switch (first) {
    case ir::magic: return "magic";
    case ir::map_version: return "map_version";
    case ir::status: return "status_bits";
    case ir::error_code: return "error_code";
    case ir::heartbeat: return "heartbeat";
    case ir::seq_begin: return "seq_begin";
    case ir::frame_counter: return "frame_counter";
    case ir::timestamp_us: return "timestamp_us";
    case ir::latency_us: return "latency_us";
    case ir::n_spheres: return "n_spheres";
    case ir::n_distances: return "n_distances";
    case ir::valid_bits: return "sphere_valid_bits";
    case ir::word_order: return "float_word_order";
    case ir::trigger_tag: return "trigger_tag_echo";
    case ir::reserved: return "reserved_target_pose";
    case ir::seq_end: return "seq_end";
    case ir::sigma_seq_begin: return "sigma_seq_begin";
    case ir::sigma_seq_end: return "sigma_seq_end";
    case kBaseTargetBase: return "base_target_blocks";
    default: return nullptr;
  }
}

const char* holding_tag(std::uint16_t first) {
  switch (first) {
    case hr::control: return "control_bits";
    case hr::trigger_tag: return "trigger_tag";
    case hr::plc_heartbeat: return "plc_heartbeat";
    case 3: return "reserved_holding";
    case kMirrorBase: return "input_mirror";
    default: return nullptr;
  }
}

std::vector<Tag> tags() {
  std::vector<Tag> out;
  for (const auto& e : kInput) {
    if (e.first == ir::spheres) {
      static const char* const kField[] = {"x_mm", "y_mm", "z_mm", "fit_rms_px"};
      for (int i = 0; i < kMaxSpheres; ++i)
        for (int k = 0; k < 4; ++k) {
          const auto a = static_cast<std::uint16_t>(ir::spheres + ir::kSphereStride * i + 2 * k);
          out.push_back({"input", a, 2, 30001u + a, "float32", -1, -1, "sphere" + std::to_string(i) + "_" + kField[k],
                         "sphere slot " + std::to_string(i) + ": " + kField[k] + " (NaN = none)"});
        }
    } else if (e.first == ir::sphere_sigma) {  // the uncertainty block (issue #11): one float32 per sphere slot
      for (int i = 0; i < kMaxSpheres; ++i) {
        const auto a = static_cast<std::uint16_t>(ir::sphere_sigma + 2 * i);
        out.push_back({"input", a, 2, 30001u + a, "float32", -1, -1, "sphere" + std::to_string(i) + "_sigma_mm",
                       "sphere slot " + std::to_string(i) + ": 3D 1 sigma of the centre in mm (NaN = none)"});
      }
    } else if (e.first == ir::distances) {
      for (int j = 0; j < kMaxDistances; ++j) {
        const auto a = static_cast<std::uint16_t>(ir::distances + 2 * j);
        out.push_back({"input", a, 2, 30001u + a, "float32", -1, -1, "distance" + std::to_string(j) + "_mm",
                       "distance slot " + std::to_string(j) + " in mm (modbus.distance_pairs; NaN = none)"});
      }
    } else {
      // A row appended to the table without a tag name here still exports
      // (named by its address) instead of ending the program.
      const char* tag = input_tag(e.first);
      out.push_back({"input", e.first, e.count, 30001u + e.first, to_string(e.type), -1, -1,
                     tag ? std::string(tag) : "input_" + std::to_string(e.first), e.content});
    }
  }
  for (const auto& e : kHolding) {
    const char* tag = holding_tag(e.first);
    out.push_back({"holding", e.first, e.count, 40001u + e.first, to_string(e.type), -1, -1,
                   tag ? std::string(tag) : "holding_" + std::to_string(e.first), e.content});
  }
  for (const auto& b : kStatus)
    out.push_back(
        {"status_bit", ir::status, 1, 30001u + ir::status, "bit", b.bit, -1, "status_" + snake(b.name), b.meaning});
  for (const auto& b : kControl)
    out.push_back(
        {"control_bit", hr::control, 1, 40001u + hr::control, "bit", b.bit, -1, "control_" + snake(b.name), b.meaning});
  for (const auto& c : kErrors)
    out.push_back({"error_code", ir::error_code, 1, 30001u + ir::error_code, "u16", -1, c.code,
                   std::string("error_") + c.name, c.meaning});
  return out;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string json_string(const std::string& s) {
  std::string q = "\"";
  for (unsigned char c : s) {
    if (c == '"' || c == '\\')
      q += '\\', q += static_cast<char>(c);
    else if (c < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      q += buf;
    } else
      q += static_cast<char>(c);
  }
  return q + "\"";
}

void json_rows(std::ostringstream& o, std::span<const RegisterEntry> t, unsigned base) {
  o << "[";
  bool first = true;
  for (const auto& e : t) {
    o << (first ? "\n    " : ",\n    ") << "{\"first\": " << e.first << ", \"count\": " << e.count
      << ", \"modicon\": " << base + e.first + 1u << ", \"type\": " << json_string(to_string(e.type))
      << ", \"content\": " << json_string(e.content) << "}";
    first = false;
  }
  o << "\n  ]";
}

void json_bits(std::ostringstream& o, std::span<const BitEntry> t) {
  o << "[";
  bool first = true;
  for (const auto& b : t) {
    o << (first ? "\n    " : ",\n    ") << "{\"bit\": " << b.bit << ", \"name\": " << json_string(b.name)
      << ", \"meaning\": " << json_string(b.meaning) << "}";
    first = false;
  }
  o << "\n  ]";
}

}  // namespace

std::string register_map_csv() {
  std::ostringstream o;
  o << "area,address,count,modicon,type,bit,value,tag,description\n";
  for (const auto& t : tags())
    o << t.area << ',' << t.address << ',' << t.count << ',' << t.modicon << ',' << t.type << ','
      << (t.bit >= 0 ? std::to_string(t.bit) : "") << ',' << (t.value >= 0 ? std::to_string(t.value) : "") << ','
      << csv_field(t.tag) << ',' << csv_field(t.description) << '\n';
  return o.str();
}

std::string register_map_json() {
  std::ostringstream o;
  o << "{\n  \"map_version\": " << kMapVersion << ",\n  \"magic\": " << kMagic
    << ",\n  \"float_word_order_register\": " << ir::word_order << ",\n  \"input_registers\": ";
  json_rows(o, kInput, 30000);
  o << ",\n  \"holding_registers\": ";
  json_rows(o, kHolding, 40000);
  o << ",\n  \"status_bits\": ";
  json_bits(o, kStatus);
  o << ",\n  \"control_bits\": ";
  json_bits(o, kControl);
  o << ",\n  \"error_codes\": [";
  bool first = true;
  for (const auto& c : kErrors) {
    o << (first ? "\n    " : ",\n    ") << "{\"code\": " << c.code << ", \"name\": " << json_string(c.name)
      << ", \"meaning\": " << json_string(c.meaning) << "}";
    first = false;
  }
  o << "\n  ],\n  \"tags\": [";
  first = true;
  for (const auto& t : tags()) {
    o << (first ? "\n    " : ",\n    ") << "{\"area\": \"" << t.area << "\", \"address\": " << t.address
      << ", \"count\": " << t.count << ", \"modicon\": " << t.modicon << ", \"type\": " << json_string(t.type);
    if (t.bit >= 0) o << ", \"bit\": " << t.bit;
    if (t.value >= 0) o << ", \"value\": " << t.value;
    o << ", \"tag\": " << json_string(t.tag) << ", \"description\": " << json_string(t.description) << "}";
    first = false;
  }
  o << "\n  ]\n}\n";
  return o.str();
}

}  // namespace modbus
}  // namespace sphered
