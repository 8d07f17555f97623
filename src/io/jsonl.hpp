#pragma once
// The replay / live JSON Lines format: one object per frame per line. The keys
// are a contract, described in docs/output.md and machine-checked by
// docs/jsonl.schema.json (the tests validate real output against it).
//
// Pure functions, any thread.
#include <cstdint>
#include <string>

#include "sphered/measurement.hpp"

namespace sphered {

// One JSON object, no trailing newline. `seq` is the line's number within its
// file (the writer's counter, JsonlWriter::next_seq()); the one-argument form
// uses the frame's sequence (replay: the frame's position, a fresh file).
std::string to_json_line(const Measurement& m, std::uint64_t seq);
std::string to_json_line(const Measurement& m);

// ISO 8601 UTC with microseconds, e.g. 2026-12-15T09:11:41.123456Z.
std::string utc_timestamp(std::int64_t realtime_ns);

// This process's run id (a random UUID drawn at first use): every line of one
// run carries it, so lines appended after a restart are told apart.
const std::string& process_run_id();

}  // namespace sphered
