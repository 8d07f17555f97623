#include "modbus/mbap.hpp"

#include <array>
#include <algorithm>

#include "sphered/version.hpp"

namespace sphered::modbus {

namespace {

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }

void put16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v >> 8));
  out.push_back(static_cast<std::uint8_t>(v & 0xFF));
}

// Writes the MBAP header for a PDU that the caller appends next; returns the
// offset of the length field so it can be patched once the PDU is complete.
std::size_t begin_reply(std::vector<std::uint8_t>& out, std::span<const std::uint8_t> req) {
  const std::size_t start = out.size();
  out.insert(out.end(), req.begin(), req.begin() + 4);  // transaction id + protocol id (0)
  put16(out, 0);
  out.push_back(req[6]);  // unit id echoed
  return start + 4;
}

void end_reply(std::vector<std::uint8_t>& out, std::size_t len_at) {
  const auto len = static_cast<std::uint16_t>(out.size() - len_at - 2);  // unit id + PDU
  out[len_at] = static_cast<std::uint8_t>(len >> 8);
  out[len_at + 1] = static_cast<std::uint8_t>(len & 0xFF);
}

HandleOutcome exception_reply(std::vector<std::uint8_t>& out, std::span<const std::uint8_t> req, std::uint8_t function,
                              std::uint8_t code, bool write = false) {
  const std::size_t at = begin_reply(out, req);
  out.push_back(static_cast<std::uint8_t>(function | 0x80));
  out.push_back(code);
  end_reply(out, at);
  return HandleOutcome{false, code, write};
}

HandleOutcome device_identification(std::span<const std::uint8_t> frame, std::span<const std::uint8_t> pdu,
                                    std::vector<std::uint8_t>& out) {
  if (pdu.size() < 2 || pdu[1] != fc::mei_device_id)
    return exception_reply(out, frame, fc::encapsulated, ex::illegal_function);  // e.g. CANopen MEI 0x0D
  if (pdu.size() != 4) return HandleOutcome{true, ex::none, false};
  const std::uint8_t code = pdu[2];
  std::uint8_t object = pdu[3];
  const DeviceIdentity& id = sphered_identity();
  const std::array<const std::string*, 7> objects{&id.vendor_name,          &id.product_code, &id.revision,
                                                  &id.vendor_url,           &id.product_name, &id.model_name,
                                                  &id.user_application_name};
  std::uint8_t first = 0, last = 0;
  switch (code) {
    case 1:  // basic stream
      first = 0, last = 2;
      break;
    case 2:  // regular stream
    case 3:  // extended stream: we have no extended objects, so it is the regular set
      first = 0, last = 6;
      break;
    case 4:  // one specific object
      if (object >= objects.size()) return exception_reply(out, frame, fc::encapsulated, ex::illegal_address);
      first = last = object;
      break;
    default: return exception_reply(out, frame, fc::encapsulated, ex::illegal_value);
  }
  // Stream access: an unknown start object restarts at the first (spec 6.21).
  if (code != 4) first = (object >= first && object <= last) ? object : first;
  const std::size_t at = begin_reply(out, frame);
  out.push_back(fc::encapsulated);
  out.push_back(fc::mei_device_id);
  out.push_back(code);
  out.push_back(0x82);  // conformity: regular identification, stream and individual access
  out.push_back(0x00);  // more follows: no (everything fits in one PDU)
  out.push_back(0x00);  // next object id
  out.push_back(static_cast<std::uint8_t>(last - first + 1));
  for (std::uint8_t o = first; o <= last; ++o) {
    const std::string& v = *objects[o];
    const std::size_t n = std::min<std::size_t>(v.size(), 64);
    out.push_back(o);
    out.push_back(static_cast<std::uint8_t>(n));
    out.insert(out.end(), v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n));
  }
  end_reply(out, at);
  return {};
}

}  // namespace

const DeviceIdentity& sphered_identity() {
  static const DeviceIdentity id{
      "sphered project", "sphered", kVersion, "", "sphered", "sphere-target measurement daemon", "sphered"};
  return id;
}

FrameScan scan_frame(std::span<const std::uint8_t> buf) {
  if (buf.size() >= 4 && be16(buf.data() + 2) != 0) return {ScanStatus::bad_protocol, 0};
  if (buf.size() < 6) return {ScanStatus::need_more, 0};
  const std::uint16_t len = be16(buf.data() + 4);
  if (len < kMinMbapLength || len > kMaxMbapLength) return {ScanStatus::bad_length, 0};
  const std::size_t total = 6u + len;
  if (buf.size() < total) return {ScanStatus::need_more, 0};
  return {ScanStatus::frame, total};
}

HandleOutcome handle_frame(std::span<const std::uint8_t> frame, RegisterBackend& backend, const RequestPolicy& policy,
                           std::vector<std::uint8_t>& out) {
  // The caller passes what scan_frame() accepted; re-check so that a misuse
  // can never read past the buffer.
  if (frame.size() < kMbapHeaderSize + 1 || frame.size() != 6u + be16(frame.data() + 4) || be16(frame.data() + 2) != 0)
    return HandleOutcome{true, ex::none, false};
  const std::span<const std::uint8_t> pdu = frame.subspan(kMbapHeaderSize);
  const std::uint8_t function = pdu[0];
  const std::uint8_t unit = frame[6];

  // Length first: a PDU whose size does not match its function code is a
  // framing attack (or a broken client) whatever else it contains.
  std::size_t expected = 0;
  bool known = true;
  switch (function) {
    case fc::read_holding:
    case fc::read_input:
    case fc::write_single: expected = 5; break;
    case fc::write_multiple:
      if (pdu.size() < 6) return HandleOutcome{true, ex::none, true};
      expected = 6u + pdu[5];
      break;
    case fc::report_server_id: expected = 1; break;
    case fc::encapsulated:
      expected = pdu.size();  // checked per MEI type below
      break;
    default: known = false;
  }
  if (known && pdu.size() != expected) return HandleOutcome{true, ex::none, function == fc::write_multiple};

  if (policy.unit_id >= 0 && unit != policy.unit_id)
    return exception_reply(out, frame, function & 0x7F, ex::gateway_target);
  if (!known) return exception_reply(out, frame, function & 0x7F, ex::illegal_function);

  switch (function) {
    case fc::read_holding:
    case fc::read_input: {
      const std::uint16_t addr = be16(pdu.data() + 1), qty = be16(pdu.data() + 3);
      if (qty < 1 || qty > kMaxReadQuantity) return exception_reply(out, frame, function, ex::illegal_value);
      std::array<std::uint16_t, kMaxReadQuantity> regs{};
      const std::uint8_t e = function == fc::read_input ? backend.read_input(addr, qty, regs.data())
                                                        : backend.read_holding(addr, qty, regs.data());
      if (e != ex::none) return exception_reply(out, frame, function, e);
      const std::size_t at = begin_reply(out, frame);
      out.push_back(function);
      out.push_back(static_cast<std::uint8_t>(2 * qty));
      for (std::uint16_t i = 0; i < qty; ++i) put16(out, regs[i]);
      end_reply(out, at);
      return {};
    }
    case fc::write_single: {
      if (!policy.may_write) return exception_reply(out, frame, function, ex::illegal_function, true);
      const std::uint16_t addr = be16(pdu.data() + 1), value = be16(pdu.data() + 3);
      const std::uint8_t e = backend.write_holding(addr, std::span<const std::uint16_t>(&value, 1));
      if (e != ex::none) return exception_reply(out, frame, function, e, true);
      const std::size_t at = begin_reply(out, frame);
      out.insert(out.end(), pdu.begin(), pdu.end());  // echo of the request
      end_reply(out, at);
      return HandleOutcome{false, ex::none, true};
    }
    case fc::write_multiple: {
      if (!policy.may_write) return exception_reply(out, frame, function, ex::illegal_function, true);
      const std::uint16_t addr = be16(pdu.data() + 1), qty = be16(pdu.data() + 3);
      if (qty < 1 || qty > kMaxWriteQuantity || pdu[5] != 2 * qty)
        return exception_reply(out, frame, function, ex::illegal_value, true);
      std::array<std::uint16_t, kMaxWriteQuantity> values{};
      for (std::uint16_t i = 0; i < qty; ++i) values[i] = be16(pdu.data() + 6 + 2 * i);
      const std::uint8_t e = backend.write_holding(addr, std::span<const std::uint16_t>(values.data(), qty));
      if (e != ex::none) return exception_reply(out, frame, function, e, true);
      const std::size_t at = begin_reply(out, frame);
      out.insert(out.end(), pdu.begin(), pdu.begin() + 5);
      end_reply(out, at);
      return HandleOutcome{false, ex::none, true};
    }
    case fc::report_server_id: {
      // libmodbus answers "LMB<version>"; we name only ourselves.
      static constexpr char kId[] = "sphered";
      const std::size_t at = begin_reply(out, frame);
      out.push_back(fc::report_server_id);
      out.push_back(static_cast<std::uint8_t>(sizeof(kId) - 1 + 2));
      out.push_back(0x01);  // server id
      out.push_back(0xFF);  // run indicator: on
      out.insert(out.end(), kId, kId + sizeof(kId) - 1);
      end_reply(out, at);
      return {};
    }
    case fc::encapsulated: return device_identification(frame, pdu, out);
    default: break;
  }
  return exception_reply(out, frame, function & 0x7F, ex::illegal_function);
}

}  // namespace sphered::modbus
