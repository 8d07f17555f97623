#pragma once
// Modbus TCP framing (MBAP) and PDU handling, independent of sockets so that
// it can be fuzzed and unit-tested byte by byte.
//
// Framing rules (stricter than libmodbus, which ignores the MBAP length and
// would execute a second PDU hidden behind the first):
//  * protocol id must be 0, MBAP length must be 2..254;
//  * the PDU must be exactly as long as the MBAP length says for its function
//    code; any mismatch closes the connection (no reply);
//  * everything else that is wrong gets an exception reply: unknown function
//    01, illegal address 02, illegal quantity / value 03, refused write 01,
//    unit id not served 0x0B.
//
// Threading: pure functions; RegisterBackend calls happen on the caller's thread.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace sphered::modbus {

inline constexpr std::size_t kMbapHeaderSize = 7;                 // transaction(2) protocol(2) length(2) unit(1)
inline constexpr std::uint16_t kMinMbapLength = 2;                // unit id + function code
inline constexpr std::uint16_t kMaxMbapLength = 254;              // unit id + 253-byte PDU
inline constexpr std::size_t kMaxFrameSize = 6 + kMaxMbapLength;  // 260

namespace fc {
inline constexpr std::uint8_t read_holding = 0x03;
inline constexpr std::uint8_t read_input = 0x04;
inline constexpr std::uint8_t write_single = 0x06;
inline constexpr std::uint8_t write_multiple = 0x10;
inline constexpr std::uint8_t report_server_id = 0x11;
inline constexpr std::uint8_t encapsulated = 0x2B;
inline constexpr std::uint8_t mei_device_id = 0x0E;
}  // namespace fc

namespace ex {
inline constexpr std::uint8_t none = 0x00;
inline constexpr std::uint8_t illegal_function = 0x01;
inline constexpr std::uint8_t illegal_address = 0x02;
inline constexpr std::uint8_t illegal_value = 0x03;
inline constexpr std::uint8_t server_failure = 0x04;
inline constexpr std::uint8_t gateway_target = 0x0B;
}  // namespace ex

inline constexpr std::uint16_t kMaxReadQuantity = 125;
inline constexpr std::uint16_t kMaxWriteQuantity = 123;

enum class ScanStatus : std::uint8_t {
  need_more,     // header or body incomplete
  frame,         // a complete frame of `size` bytes starts the buffer
  bad_protocol,  // protocol id != 0: close
  bad_length,    // MBAP length outside 2..254: close
};

struct FrameScan {
  ScanStatus status = ScanStatus::need_more;
  std::size_t size = 0;
};

// Looks at the start of `buf` (the unconsumed bytes of a connection).
FrameScan scan_frame(std::span<const std::uint8_t> buf);

// The register side, implemented by PlcStateMachine. Each call returns
// ex::none or an exception code; `out` has room for `count` registers.
class RegisterBackend {
 public:
  virtual ~RegisterBackend() = default;
  virtual std::uint8_t read_input(std::uint16_t addr, std::uint16_t count, std::uint16_t* out) = 0;
  virtual std::uint8_t read_holding(std::uint16_t addr, std::uint16_t count, std::uint16_t* out) = 0;
  // All-or-nothing: validates every address and value before applying any.
  virtual std::uint8_t write_holding(std::uint16_t addr, std::span<const std::uint16_t> values) = 0;
};

struct RequestPolicy {
  bool may_write = true;  // peer is in modbus.write_allow
  int unit_id = -1;       // -1: serve every unit id; else only this one
};

struct DeviceIdentity {
  std::string vendor_name;
  std::string product_code;
  std::string revision;
  std::string vendor_url;
  std::string product_name;
  std::string model_name;
  std::string user_application_name;
};
// sphered's identity for FC 0x2B/0x0E and FC 0x11 (no library versions).
const DeviceIdentity& sphered_identity();

struct HandleOutcome {
  bool close = false;                 // framing violation: drop the connection, send nothing
  std::uint8_t exception = ex::none;  // exception code sent, if any
  bool write = false;                 // the request was a write (FC06/FC16)
};

// Handles one complete frame (as found by scan_frame: status == frame) and
// appends the reply frame to `out` unless the outcome is close.
HandleOutcome handle_frame(std::span<const std::uint8_t> frame, RegisterBackend& backend, const RequestPolicy& policy,
                           std::vector<std::uint8_t>& out);

}  // namespace sphered::modbus
