#pragma once
// One fuzz input -> the server's own framing and PDU handling, exactly as a
// connection's receive buffer is processed, against the real state machine.
// Shared by the libFuzzer target and the corpus replay test (g++).
#include <cstddef>
#include <cstdint>
#include <string>

namespace sphered::fuzz {

// Input layout: byte 0 selects the request policy (bit 0: writes allowed,
// bit 1: only unit id 1 served, bit 2: CDAB); the rest is the TCP byte stream.
// Returns "" if every reply was well-formed and the state stayed consistent,
// else a description of the first violation.
std::string run_modbus_frames(const std::uint8_t* data, std::size_t size);

}  // namespace sphered::fuzz
