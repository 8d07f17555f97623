// Byte-level framing and PDU rules of the server's own Modbus TCP parser.
#include <gtest/gtest.h>

#include "modbus_test_util.hpp"
#include "modbus/mbap.hpp"
#include "modbus/plc_state.hpp"
#include "sphered/version.hpp"

using namespace sphered;
using namespace sphered::modbus;
using sphered::modbus::testing::mbap;
using sphered::modbus::testing::read_pdu;
using Bytes = std::vector<std::uint8_t>;

namespace {

class MbapTest : public ::testing::Test {
 protected:
  HandleOutcome handle(const Bytes& frame, RequestPolicy p = {}) {
    out.clear();
    const auto scan = scan_frame(frame);
    EXPECT_EQ(scan.status, ScanStatus::frame);
    EXPECT_EQ(scan.size, frame.size());
    return handle_frame(frame, sm, p, out);
  }
  // Exception code of the reply, or -1 if it is not an exception.
  int exception_of(const Bytes& reply, std::uint8_t function) {
    if (reply.size() != 9 || reply[7] != (function | 0x80)) return -1;
    return reply[8];
  }

  StatusBoard status;
  MeasurementControl control;
  TriggerGate gate{control};
  PlcStateMachine sm{ModbusConfig{}, status, control, gate, SteadyTime{}};
  Bytes out;
};

TEST_F(MbapTest, ScanFrameRules) {
  EXPECT_EQ(scan_frame(Bytes{}).status, ScanStatus::need_more);
  EXPECT_EQ(scan_frame(Bytes{0, 1, 0, 0, 0}).status, ScanStatus::need_more);
  EXPECT_EQ(scan_frame(Bytes{0, 1, 0, 1}).status, ScanStatus::bad_protocol) << "rejected as soon as it is visible";
  EXPECT_EQ(scan_frame(mbap(1, {}, 1, 0)).status, ScanStatus::bad_length);
  EXPECT_EQ(scan_frame(mbap(1, {}, 1, 1)).status, ScanStatus::bad_length);
  EXPECT_EQ(scan_frame(mbap(1, {}, 1, 255)).status, ScanStatus::bad_length);
  EXPECT_EQ(scan_frame(mbap(1, {}, 1, 0xFFFF)).status, ScanStatus::bad_length);
  const Bytes f = mbap(1, read_pdu(4, 0, 1));
  EXPECT_EQ(scan_frame(Bytes(f.begin(), f.end() - 1)).status, ScanStatus::need_more);
  Bytes two = f;
  two.insert(two.end(), f.begin(), f.end());
  const auto s = scan_frame(two);
  EXPECT_EQ(s.status, ScanStatus::frame);
  EXPECT_EQ(s.size, f.size()) << "pipelined frames are taken one by one";
}

TEST_F(MbapTest, ReadInputReply) {
  EXPECT_FALSE(handle(mbap(0x1234, read_pdu(4, 0, 2), 9)).close);
  ASSERT_EQ(out.size(), 7u + 2 + 4);
  EXPECT_EQ(out[0], 0x12);
  EXPECT_EQ(out[1], 0x34);
  EXPECT_EQ(out[2], 0);
  EXPECT_EQ(out[3], 0);
  EXPECT_EQ((out[4] << 8) | out[5], 7);
  EXPECT_EQ(out[6], 9) << "unit id echoed";
  EXPECT_EQ(out[7], 4);
  EXPECT_EQ(out[8], 4);
  EXPECT_EQ((out[9] << 8) | out[10], 0x5350);
  EXPECT_EQ((out[11] << 8) | out[12], 1);
}

TEST_F(MbapTest, SmuggledSecondPduClosesWithoutExecuting) {
  // One MBAP header whose length covers a read and a hidden write of the
  // control word (trigger enable): libmodbus would execute the write.
  Bytes pdu = read_pdu(4, 0, 1);
  const Bytes write{6, 0, 0, 0, 1};
  pdu.insert(pdu.end(), write.begin(), write.end());
  const auto r = handle(mbap(1, pdu));
  EXPECT_TRUE(r.close);
  EXPECT_TRUE(out.empty());
  EXPECT_FALSE(control.trigger_mode());
}

TEST_F(MbapTest, LengthMismatchesClose) {
  Bytes extra = read_pdu(3, 0, 1);
  extra.push_back(0);
  EXPECT_TRUE(handle(mbap(1, extra)).close);
  EXPECT_TRUE(handle(mbap(1, {4, 0, 0, 0})).close) << "short read PDU";
  EXPECT_TRUE(handle(mbap(1, {0x10, 0, 0, 0, 1})).close) << "FC16 without byte count";
  EXPECT_TRUE(handle(mbap(1, {0x10, 0, 0, 0, 1, 2, 0})).close) << "FC16 byte count says 2, only 1 follows";
  EXPECT_TRUE(handle(mbap(1, {0x10, 0, 0, 0, 1, 2, 0, 1, 0})).close) << "FC16 trailing byte";
  EXPECT_TRUE(handle(mbap(1, {0x11, 0})).close);
  EXPECT_TRUE(handle(mbap(1, {0x2B, 0x0E, 1})).close);
  EXPECT_TRUE(out.empty());
}

TEST_F(MbapTest, Exceptions) {
  handle(mbap(1, read_pdu(4, 0, 0)));
  EXPECT_EQ(exception_of(out, 4), 3) << "quantity 0";
  handle(mbap(1, read_pdu(4, 0, 126)));
  EXPECT_EQ(exception_of(out, 4), 3) << "quantity 126";
  handle(mbap(1, read_pdu(4, static_cast<std::uint16_t>(kInputCount - 10), 30)));  // past the last input register
  EXPECT_EQ(exception_of(out, 4), 2);
  handle(mbap(1, read_pdu(3, 500, 1)));
  EXPECT_EQ(exception_of(out, 3), 2);
  handle(mbap(1, {6, 0x03, 0xE8, 0, 1}));
  EXPECT_EQ(exception_of(out, 6), 2) << "the mirror is read-only";
  handle(mbap(1, {6, 0, 0, 0x01, 0}));
  EXPECT_EQ(exception_of(out, 6), 3) << "undefined control bit";
  handle(mbap(1, {0x10, 0, 0, 0, 2, 2, 0, 1}));
  EXPECT_EQ(exception_of(out, 0x10), 3) << "byte count != 2 x quantity";
  handle(mbap(1, {0x10, 0, 0, 0, 0, 0}));
  EXPECT_EQ(exception_of(out, 0x10), 3) << "quantity 0";
  for (std::uint8_t f : {0x01, 0x02, 0x05, 0x07, 0x08, 0x0F, 0x14, 0x16, 0x17, 0x18, 0x2A, 0x64}) {
    handle(mbap(1, {f, 0, 0, 0, 1}));
    EXPECT_EQ(exception_of(out, f), 1) << int(f);
  }
  handle(mbap(1, {0x84, 0, 0}));
  EXPECT_EQ(exception_of(out, 0x04), 1) << "a request with the exception bit";
  handle(mbap(1, {0x2B, 0x0D, 0, 0, 0}));
  EXPECT_EQ(exception_of(out, 0x2B), 1) << "CANopen MEI";
}

TEST_F(MbapTest, WritesNeedPermission) {
  RequestPolicy ro;
  ro.may_write = false;
  auto r = handle(mbap(1, {6, 0, 0, 0, 1}), ro);
  EXPECT_EQ(exception_of(out, 6), 1);
  EXPECT_TRUE(r.write);
  handle(mbap(1, {0x10, 0, 0, 0, 1, 2, 0, 1}), ro);
  EXPECT_EQ(exception_of(out, 0x10), 1);
  EXPECT_FALSE(control.trigger_mode());
  handle(mbap(1, read_pdu(3, 0, 1)), ro);
  EXPECT_EQ(exception_of(out, 3), -1) << "reading is fine";

  handle(mbap(1, {6, 0, 0, 0, 1}));
  EXPECT_EQ(out.size(), 12u);
  EXPECT_EQ(Bytes(out.begin() + 7, out.end()), (Bytes{6, 0, 0, 0, 1})) << "FC06 echoes the request";
  EXPECT_TRUE(control.trigger_mode());
  handle(mbap(1, {0x10, 0, 1, 0, 2, 4, 0, 5, 0, 6}));
  EXPECT_EQ(Bytes(out.begin() + 7, out.end()), (Bytes{0x10, 0, 1, 0, 2}));
  std::uint16_t regs[2];
  ASSERT_EQ(sm.read_holding(1, 2, regs), ex::none);
  EXPECT_EQ(regs[0], 5);
  EXPECT_EQ(regs[1], 6);
}

TEST_F(MbapTest, UnitIdFilter) {
  RequestPolicy p;
  p.unit_id = 5;
  handle(mbap(1, read_pdu(4, 0, 1), 6), p);
  EXPECT_EQ(exception_of(out, 4), 0x0B);
  handle(mbap(1, read_pdu(4, 0, 1), 5), p);
  EXPECT_EQ(exception_of(out, 4), -1);
  handle(mbap(1, read_pdu(4, 0, 1), 0xFF));
  EXPECT_EQ(exception_of(out, 4), -1) << "default: any unit id";
}

TEST_F(MbapTest, ReportServerIdDoesNotLeakTheLibrary) {
  handle(mbap(1, {0x11}));
  ASSERT_GT(out.size(), 9u);
  const std::string body(out.begin() + 9, out.end());
  EXPECT_EQ(out[7], 0x11);
  EXPECT_EQ(out[8], out.size() - 9);
  EXPECT_EQ(body.find("LMB"), std::string::npos);
  EXPECT_NE(body.find("sphered"), std::string::npos);
}

TEST_F(MbapTest, DeviceIdentification) {
  handle(mbap(1, {0x2B, 0x0E, 1, 0}));
  ASSERT_GT(out.size(), 14u);
  EXPECT_EQ(out[7], 0x2B);
  EXPECT_EQ(out[8], 0x0E);
  EXPECT_EQ(out[9], 1);
  EXPECT_EQ(out[12], 0);  // next object id
  ASSERT_EQ(out[13], 3);  // vendor, product code, revision
  std::vector<std::string> objs;
  std::size_t p = 14;
  for (int i = 0; i < 3; ++i) {
    ASSERT_LT(p + 1, out.size());
    EXPECT_EQ(out[p], i);
    const std::size_t n = out[p + 1];
    ASSERT_LE(p + 2 + n, out.size());
    objs.emplace_back(out.begin() + static_cast<std::ptrdiff_t>(p + 2),
                      out.begin() + static_cast<std::ptrdiff_t>(p + 2 + n));
    p += 2 + n;
  }
  EXPECT_EQ(p, out.size());
  EXPECT_EQ(objs[1], "sphered");
  EXPECT_EQ(objs[2], kVersion);

  handle(mbap(1, {0x2B, 0x0E, 4, 4}));
  ASSERT_GT(out.size(), 15u);
  EXPECT_EQ(out[13], 1);
  EXPECT_EQ(out[14], 4);
  EXPECT_EQ(std::string(out.begin() + 16, out.end()), "sphered") << "product name";
  handle(mbap(1, {0x2B, 0x0E, 2, 0x50}));
  EXPECT_EQ(out[13], 7) << "unknown start object: stream restarts at 0";
  handle(mbap(1, {0x2B, 0x0E, 4, 0x09}));
  EXPECT_EQ(exception_of(out, 0x2B), 2);
  handle(mbap(1, {0x2B, 0x0E, 5, 0}));
  EXPECT_EQ(exception_of(out, 0x2B), 3);
}

}  // namespace
