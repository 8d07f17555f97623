#pragma once
// Appends JSON Lines to output.jsonl with size-bounded rotation.
//
// * seq: on opening an existing file the writer continues after the last
//   complete line's "seq" (or, if the file is empty, the newest rotated
//   file's), so seq stays unique within a file and increasing across the
//   rotated set, also after a restart. A partial last line (a crash mid-write)
//   is terminated first so the next line starts on its own.
// * rotation (max_bytes > 0): before a line would take the file past
//   max_bytes, FILE is renamed FILE.1 (FILE.1 -> FILE.2 ... up to FILE.keep,
//   the oldest dropped) and a new FILE is started; keep = 0 drops the old file.
//   The writer owns the file: do not rotate it with logrotate as well.
// * "-" writes to stdout (no rotation, seq from 0).
//
// Threading: one thread at a time (the runtime's measurement thread); the
// object may be created on another thread and handed over.
#include <cstdint>
#include <cstdio>
#include <string>

namespace sphered {

struct JsonlRotation {
  std::uint64_t max_bytes = 0;  // output.jsonl_max_mb (0 = never rotate)
  int keep = 0;                 // output.jsonl_keep: rotated files kept
};

class JsonlWriter {
 public:
  // Opens (appends to) `path`. Throws StartupError naming output.jsonl if it
  // cannot be opened.
  JsonlWriter(std::string path, JsonlRotation rotation);
  ~JsonlWriter();
  JsonlWriter(const JsonlWriter&) = delete;
  JsonlWriter& operator=(const JsonlWriter&) = delete;

  // The seq the next line must carry.
  std::uint64_t next_seq() const { return next_seq_; }
  // Writes `line` plus '\n' and flushes (a reader tailing the file sees each
  // result at once); rotates first when needed. Returns false when the write
  // failed (errno describes it); the seq is consumed either way.
  bool write(const std::string& line);
  void set_rotation(JsonlRotation r) { rotation_ = r; }
  const std::string& path() const { return path_; }
  std::uint64_t rotations() const { return rotations_; }

 private:
  void open_append();
  bool rotate();

  std::string path_;
  JsonlRotation rotation_;
  std::FILE* f_ = nullptr;
  bool stdout_ = false;
  std::uint64_t size_ = 0;
  std::uint64_t next_seq_ = 0;
  std::uint64_t rotations_ = 0;
};

// The "seq" of the last complete line of a JSON Lines file, if any (reads
// only the file's tail). For JsonlWriter and its tests.
bool last_jsonl_seq(const std::string& path, std::uint64_t& seq);

}  // namespace sphered
