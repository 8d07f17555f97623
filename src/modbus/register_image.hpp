#pragma once
// Encoding of one published result into the 122-register block (register map
// v1). Pure functions: the poll thread encodes each shown result once, and the
// tests decode with the same word-order rules a PLC uses.
#include <array>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "modbus/modbus_config.hpp"
#include "modbus/register_map.hpp"
#include "sphered/state/result_store.hpp"

namespace sphered::modbus {

using RegisterBlock = std::array<std::uint16_t, kInputCount>;

// u32/u64: high word first, always. float32: in the configured word order.
void put_u32(std::uint16_t* r, std::uint32_t v);
void put_u64(std::uint16_t* r, std::uint64_t v);
void put_f32(std::uint16_t* r, float v, FloatWordOrder order);
std::uint32_t get_u32(const std::uint16_t* r);
std::uint64_t get_u64(const std::uint16_t* r);
float get_f32(const std::uint16_t* r, FloatWordOrder order);

// Fills every result field (registers 6..121, the target blocks, and the constant words 0, 1, 19)
// from `r` (nullptr = nothing published yet: seq 0, counts 0, NaN slots).
// Status, error and heartbeat (2..5) are left to the caller.
void encode_result(const PublishedResult* r, std::span<const std::pair<int, int>> distance_pairs, FloatWordOrder order,
                   RegisterBlock& block);

}  // namespace sphered::modbus
