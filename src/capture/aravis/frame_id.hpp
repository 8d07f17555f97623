#pragma once
// Unwraps a camera's frame counter to a monotonic 64-bit id.
//
// GigE Vision (GVSP, without extended ids) carries a 16-bit block id that
// skips 0: ... 65534, 65535, 1, 2 ... Some devices count 0..65535, USB3 Vision
// and GVSP extended ids are 64 bit. The unwrapper starts in GVSP mode and
// switches for good when it sees a 0 (plain 16 bit) or an id above 0xFFFF
// (64 bit, passed through with the accumulated offset).
//
// Pure value type, no I/O; not thread-safe (one per capture thread).
#include <cstdint>

namespace sphered::aravis {

class FrameIdUnwrapper {
 public:
  enum class Mode : std::uint8_t { gvsp16, plain16, wide64 };

  // A backward step larger than this is a camera restart (counter reset),
  // not a late frame: the id then continues one after the last one.
  static constexpr std::uint64_t kMaxReorder = 1024;

  // Maps a raw id to the 64-bit sequence. Late (reordered) frames map below
  // the newest id without moving the state; duplicates map to the same id.
  std::uint64_t unwrap(std::uint64_t raw);

  // After a reconnect the camera's counter may restart anywhere: the next raw
  // id maps to last + 1 so the 64-bit ids stay strictly increasing.
  void rebase() { rebase_ = true; }

  Mode mode() const { return mode_; }
  bool has_value() const { return have_; }
  std::uint64_t last() const { return last_; }

 private:
  std::uint64_t modulus() const;
  std::uint64_t position(std::uint64_t raw) const;  // raw -> 0-based position within one period

  Mode mode_ = Mode::gvsp16;
  bool have_ = false;
  bool rebase_ = false;
  std::uint64_t last_raw_ = 0;
  std::uint64_t last_ = 0;
};

}  // namespace sphered::aravis
