#include "frame_id.hpp"

namespace sphered::aravis {

std::uint64_t FrameIdUnwrapper::modulus() const {
  switch (mode_) {
    case Mode::gvsp16: return 65535;   // ids 1..65535
    case Mode::plain16: return 65536;  // ids 0..65535
    case Mode::wide64: return 0;       // no wrap in practice
  }
  return 0;
}

std::uint64_t FrameIdUnwrapper::position(std::uint64_t raw) const { return mode_ == Mode::gvsp16 ? raw - 1 : raw; }

std::uint64_t FrameIdUnwrapper::unwrap(std::uint64_t raw) {
  // Mode changes are one-way: a single observation proves the counter's width.
  if (raw > 0xFFFF) {
    mode_ = Mode::wide64;
  } else if (raw == 0 && mode_ == Mode::gvsp16) {
    mode_ = Mode::plain16;
  }

  if (!have_) {
    have_ = true;
    rebase_ = false;
    last_raw_ = raw;
    last_ = raw;
    return last_;
  }
  if (rebase_) {
    rebase_ = false;
    last_raw_ = raw;
    return ++last_;
  }

  std::uint64_t forward = 0, backward = 0;
  if (mode_ == Mode::wide64) {
    if (raw >= last_raw_)
      forward = raw - last_raw_;
    else
      backward = last_raw_ - raw;
  } else {
    // In gvsp16 mode every id seen so far is >= 1 (a 0 switches the mode),
    // so position() never underflows.
    const std::uint64_t m = modulus();
    const std::uint64_t d = (position(raw) + m - position(last_raw_)) % m;
    if (d <= m / 2)
      forward = d;
    else
      backward = m - d;
  }

  if (forward > 0 || backward == 0) {
    if (forward == 0) return last_;  // duplicate
    last_raw_ = raw;
    last_ += forward;
    return last_;
  }
  if (backward <= kMaxReorder && backward <= last_) return last_ - backward;  // late frame
  // Counter reset (camera rebooted or was re-armed): continue after the last id.
  last_raw_ = raw;
  return ++last_;
}

}  // namespace sphered::aravis
