#pragma once
// Register map v1: the contract between sphered and the PLC, as data.
// The server (register_image.cpp, plc_state.cpp), the documentation table in
// docs/modbus.md (checked by tests/modbus/test_register_map.cpp against
// register_map_markdown()) and the tests all derive from these constants and
// tables. Addresses are 0-based PDU addresses. Changing a number here is a
// breaking change for every PLC program: append, never move.
#include <cstdint>

#include "sphered/enum_names.hpp"
#include <span>
#include <string>

namespace sphered::modbus {

inline constexpr std::uint16_t kMagic = 0x5350;  // "SP"
inline constexpr std::uint16_t kMapVersion = 1;
inline constexpr int kMaxSpheres = 8;
inline constexpr int kMaxDistances = 8;

// Input registers (FC04) 0..kInputCount-1; mirrored read-only as holding
// registers kMirrorBase.. (FC03). The v1 block 0..kBlockSize-1 is one read
// (<= 125 registers) bracketed by seq begin / seq end; registers appended
// after it (never moved) form further blocks, each bracketed by its own copy
// of the sequence number.
inline constexpr std::uint16_t kBlockSize = 122;
// Appended blocks end here (input registers 0..kInputCount-1 exist; the
// mirror covers them all). 122..141: the per-sphere uncertainty block of
// issue #11; 142..333: the target blocks; 334..403: the base-frame block
// (registration, issue #12); 404..563: the target poses in the robot base
// frame (issue #12).
inline constexpr int kMaxTargets = 4;
inline constexpr std::uint16_t kTargetBase = 142;
inline constexpr std::uint16_t kTargetStride = 48;
inline constexpr std::uint16_t kBaseTargetBase = 404;
inline constexpr std::uint16_t kBaseTargetStride = 40;
inline constexpr std::uint16_t kInputCount = 564;
inline constexpr std::uint16_t kMirrorBase = 1000;
// Holding registers 0..kWritableCount-1 are the only writable ones.
inline constexpr std::uint16_t kWritableCount = 26;

namespace ir {  // input register addresses
inline constexpr std::uint16_t magic = 0;
inline constexpr std::uint16_t map_version = 1;
inline constexpr std::uint16_t status = 2;
inline constexpr std::uint16_t error_code = 3;
inline constexpr std::uint16_t heartbeat = 4;      // u32
inline constexpr std::uint16_t seq_begin = 6;      // u32
inline constexpr std::uint16_t frame_counter = 8;  // u32
inline constexpr std::uint16_t timestamp_us = 10;  // u64
inline constexpr std::uint16_t latency_us = 14;    // u32
inline constexpr std::uint16_t n_spheres = 16;
inline constexpr std::uint16_t n_distances = 17;
inline constexpr std::uint16_t valid_bits = 18;
inline constexpr std::uint16_t word_order = 19;
inline constexpr std::uint16_t spheres = 20;  // + kSphereStride * i: x, y, z, rms (float32 each)
inline constexpr std::uint16_t kSphereStride = 8;
inline constexpr std::uint16_t distances = 84;     // + 2 * j (float32)
inline constexpr std::uint16_t trigger_tag = 100;  // tag of the trigger this result answers
inline constexpr std::uint16_t reserved = 101;     // 101..119 read 0 (target poses are appended from 142)
inline constexpr std::uint16_t reserved_end = 119;
inline constexpr std::uint16_t seq_end = 120;  // u32
// Appended after v1 (issue #11): per-sphere uncertainty.
inline constexpr std::uint16_t sigma_seq_begin = 122;  // u32, = seq of the v1 block this belongs to
inline constexpr std::uint16_t sphere_sigma = 124;     // + 2 * i: 3D 1 sigma of sphere i, mm (float32)
inline constexpr std::uint16_t sigma_seq_end = 140;    // u32
// Target block t (issue #12, docs/targets.md) at kTargetBase + kTargetStride * t,
// bracketed by its own copies of the result sequence number. Offsets:
namespace target {
inline constexpr std::uint16_t seq_begin = 0;        // u32, = 6-7 of the same result
inline constexpr std::uint16_t flags = 2;            // bits: target_bit::*
inline constexpr std::uint16_t matched = 3;          // spheres matched by distance
inline constexpr std::uint16_t used = 4;             // spheres in the pose
inline constexpr std::uint16_t used_bits = 5;        // bit k: the target's sphere k is in the pose
inline constexpr std::uint16_t position = 6;         // float32 x, y, z mm (camera frame)
inline constexpr std::uint16_t quaternion = 12;      // float32 w, x, y, z
inline constexpr std::uint16_t euler_zyx = 20;       // float32 rz, ry, rx deg (R = Rz Ry Rx)
inline constexpr std::uint16_t rms = 26;             // float32 mm
inline constexpr std::uint16_t sigma_position = 28;  // float32 x, y, z mm (1 sigma)
inline constexpr std::uint16_t sigma_rotation = 34;  // float32 about x, y, z deg (1 sigma)
inline constexpr std::uint16_t scale_error = 40;     // float32 running scale error, ppm
inline constexpr std::uint16_t scale_sigma = 42;     // float32 its 1 sigma, ppm
inline constexpr std::uint16_t reserved = 44;        // 44..45 read 0
inline constexpr std::uint16_t seq_end = 46;         // u32
}  // namespace target
// Appended (issue #12): the spheres in the robot base frame (registration:).
inline constexpr std::uint16_t base_seq_begin = 334;      // u32, = seq of the v1 block this belongs to
inline constexpr std::uint16_t base_flags = 336;          // bit 0: registration configured (values below are served)
inline constexpr std::uint16_t base_recorded_pose = 337;  // robot pose index recorded with this result (0 = none)
inline constexpr std::uint16_t base_spheres = 338;        // + kBaseStride * i: x, y, z base mm, 3D 1 sigma mm (float32)
inline constexpr std::uint16_t kBaseStride = 8;
inline constexpr std::uint16_t base_seq_end = 402;  // u32
// Appended (issue #12): target t's pose in the robot base frame at
// kBaseTargetBase + kBaseTargetStride * t (the same target as the camera-frame
// block 142 + 48 t), bracketed by its own copies of the sequence number.
namespace base_target {
inline constexpr std::uint16_t seq_begin = 0;        // u32, = 6-7 of the same result
inline constexpr std::uint16_t flags = 2;            // bits: base_target_bit::*
inline constexpr std::uint16_t reserved = 3;         // reads 0
inline constexpr std::uint16_t position = 4;         // float32 x, y, z mm (robot base frame)
inline constexpr std::uint16_t quaternion = 10;      // float32 w, x, y, z: rotation target -> base
inline constexpr std::uint16_t euler_zyx = 18;       // float32 rz, ry, rx deg (R = Rz Ry Rx)
inline constexpr std::uint16_t sigma_position = 24;  // float32 x, y, z mm (1 sigma, base axes)
inline constexpr std::uint16_t sigma_rotation = 30;  // float32 about the base x, y, z deg (1 sigma)
inline constexpr std::uint16_t reserved_end = 36;    // 36..37 read 0
inline constexpr std::uint16_t seq_end = 38;         // u32
}  // namespace base_target
}  // namespace ir

namespace target_bit {                 // bits of a target block's flags register
inline constexpr int valid = 0;        // the pose is valid
inline constexpr int in_view = 1;      // >= 2 of its spheres matched
inline constexpr int outlier = 2;      // a matched sphere was left out (moved or damaged)
inline constexpr int scale_alarm = 3;  // running scale error above targets[].max_scale_error_ppm
inline constexpr int configured = 4;   // a target is configured for this block
}  // namespace target_bit

namespace base_target_bit {           // bits of a base-frame target block's flags register
inline constexpr int valid = 0;       // the base-frame pose is served: target pose valid and registration loaded
inline constexpr int registered = 1;  // `registration:` is configured
inline constexpr int configured = 2;  // a target is configured for this block
}  // namespace base_target_bit

namespace hr {  // writable holding register addresses
inline constexpr std::uint16_t control = 0;
inline constexpr std::uint16_t trigger_tag = 1;
inline constexpr std::uint16_t plc_heartbeat = 2;
// 3..9: reserved; writes are stored and read back, and have no effect.
// 10..25: the robot's flange pose for live registration capture (issue #12,
// docs/registration.md), latched at the trigger's rising edge.
inline constexpr std::uint16_t pose_index = 10;       // the robot's pose number 1.. (0 = do not record)
inline constexpr std::uint16_t pose_convention = 11;  // 1 kuka, 2 abb, 3 fanuc, 4 ur
inline constexpr std::uint16_t pose_values = 12;      // 7 x float32: the convention's columns and units
inline constexpr int kPoseValues = 7;
}  // namespace hr

namespace status_bit {  // bits of input register 2
inline constexpr int running = 0;
inline constexpr int camera_ok = 1;
inline constexpr int calibration_valid = 2;
inline constexpr int result_valid = 3;
inline constexpr int busy = 4;
inline constexpr int trigger_ready = 5;
inline constexpr int trigger_ack = 6;
inline constexpr int error = 7;
inline constexpr int inspection_completed = 8;
inline constexpr int heartbeat = 9;
inline constexpr int results_overrun = 10;
inline constexpr int offline = 11;
// Appended (map v1 stays compatible: bits 0-11 keep their meaning).
inline constexpr int result_stale = 12;
inline constexpr int output_failing = 13;
// Appended (issue #12).
inline constexpr int scale_alarm = 14;
}  // namespace status_bit

namespace control_bit {  // bits of holding register 0
inline constexpr int trigger_enable = 0;
inline constexpr int trigger = 1;
inline constexpr int result_ack = 2;
inline constexpr int clear_error = 3;
inline constexpr int set_offline = 4;
inline constexpr int buffer_results = 5;
inline constexpr std::uint16_t kDefinedMask = 0x003F;  // other bits set -> exception 03
}  // namespace control_bit

enum class RegType : std::uint8_t { u16, bits, u32, u64, f32 };
inline constexpr EnumTable<RegType, 5> kRegTypeNames{{{RegType::u16, "u16"},
                                                      {RegType::bits, "bits"},
                                                      {RegType::u32, "u32"},
                                                      {RegType::u64, "u64"},
                                                      {RegType::f32, "float32"}}};
const char* to_string(RegType t);

struct RegisterEntry {
  std::uint16_t first;
  std::uint16_t count;  // registers covered
  RegType type;
  const char* content;
};

struct BitEntry {
  int bit;
  const char* name;
  const char* meaning;
};

struct ErrorEntry {
  std::uint16_t code;
  const char* name;  // to_string(ErrorCode)
  const char* meaning;
};

std::span<const RegisterEntry> input_register_table();
std::span<const RegisterEntry> holding_register_table();
std::span<const BitEntry> status_bit_table();
std::span<const BitEntry> control_bit_table();
std::span<const ErrorEntry> error_code_table();
std::span<const RegisterEntry> target_block_table();  // offsets within one target block
std::span<const BitEntry> target_bit_table();
std::span<const RegisterEntry> base_target_block_table();  // offsets within one base-frame target block
std::span<const BitEntry> base_target_bit_table();

// The markdown tables of docs/modbus.md ("Register map v1" ... "Error codes"),
// generated from the tables above.
std::string register_map_markdown();

// The same tables for PLC tag import (`sphered --register-map csv|json`).
// CSV: one header line, then one row per tag: the registers of the input and
// holding tables (the sphere and distance blocks expanded to one float tag per
// value), then the status bits, control bits and error codes. Columns:
//   area,address,count,modicon,type,bit,value,tag,description
// area: input | holding | status_bit | control_bit | error_code; address:
// 0-based PDU address (bits: their register; error codes: register 3);
// modicon: the 1-based 3xxxx/4xxxx name; bit: bit number (bits only); value:
// the error code (error codes only). JSON: {"map_version", "float_word_order_register",
// "input_registers", "holding_registers" (the table rows as in docs/modbus.md:
// first, count, modicon, type, content), "tags" (the CSV rows), "status_bits",
// "control_bits", "error_codes"}.
std::string register_map_csv();
std::string register_map_json();

}  // namespace sphered::modbus
