#include "modbus/register_image.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>

namespace sphered::modbus {

void put_u32(std::uint16_t* r, std::uint32_t v) {
  r[0] = static_cast<std::uint16_t>(v >> 16);
  r[1] = static_cast<std::uint16_t>(v & 0xFFFF);
}

void put_u64(std::uint16_t* r, std::uint64_t v) {
  put_u32(r, static_cast<std::uint32_t>(v >> 32));
  put_u32(r + 2, static_cast<std::uint32_t>(v & 0xFFFFFFFFu));
}

// Packed by hand: libmodbus 3.1.6's modbus_set_float_abcd() & co. are
// mislabelled (they byte-swap on little-endian hosts), so we do not use them.
void put_f32(std::uint16_t* r, float v, FloatWordOrder order) {
  const auto bits = std::bit_cast<std::uint32_t>(v);
  const auto hi = static_cast<std::uint16_t>(bits >> 16), lo = static_cast<std::uint16_t>(bits & 0xFFFF);
  if (order == FloatWordOrder::abcd) {
    r[0] = hi, r[1] = lo;
  } else {
    r[0] = lo, r[1] = hi;
  }
}

std::uint32_t get_u32(const std::uint16_t* r) { return (static_cast<std::uint32_t>(r[0]) << 16) | r[1]; }
std::uint64_t get_u64(const std::uint16_t* r) {
  return (static_cast<std::uint64_t>(get_u32(r)) << 32) | get_u32(r + 2);
}

float get_f32(const std::uint16_t* r, FloatWordOrder order) {
  const std::uint32_t bits = order == FloatWordOrder::abcd ? (static_cast<std::uint32_t>(r[0]) << 16) | r[1]
                                                           : (static_cast<std::uint32_t>(r[1]) << 16) | r[0];
  return std::bit_cast<float>(bits);
}

namespace {

template <typename T>
T clamp_to(std::int64_t v) {
  return static_cast<T>(std::clamp<std::int64_t>(v, 0, static_cast<std::int64_t>(std::numeric_limits<T>::max())));
}

// Slot i serves the sphere whose stable id is i (docs/targets.md), so a PLC's
// "sphere 1" stays the same physical sphere from frame to frame.
const SphereResult* slot(const Measurement& m, int i) {
  for (const SphereResult& s : m.spheres)
    if (s.id == i) return &s;
  return nullptr;
}

constexpr std::uint16_t bit(int b) { return static_cast<std::uint16_t>(1u << b); }

// One block per configured target (docs/targets.md); the pose and its sigma
// only when valid (NaN otherwise), the running scale error whenever known.
void encode_targets(const Measurement& m, std::uint32_t seq, FloatWordOrder order, RegisterBlock& b) {
  for (std::size_t t = 0; t < m.targets.size() && t < static_cast<std::size_t>(kMaxTargets); ++t) {
    const TargetResult& tr = m.targets[t];
    std::uint16_t* base = &b[kTargetBase + kTargetStride * t];
    put_u32(base + ir::target::seq_begin, seq);
    put_u32(base + ir::target::seq_end, seq);
    std::uint16_t flags = bit(target_bit::configured);
    if (tr.valid) flags |= bit(target_bit::valid);
    if (tr.spheres_matched >= 2) flags |= bit(target_bit::in_view);
    if (tr.scale_alarm) flags |= bit(target_bit::scale_alarm);
    std::uint16_t used = 0;
    for (std::size_t k = 0; k < tr.spheres.size() && k < 16; ++k) {
      if (tr.spheres[k].outlier) flags |= bit(target_bit::outlier);
      if (tr.spheres[k].used) used = static_cast<std::uint16_t>(used | (1u << k));
    }
    base[ir::target::flags] = flags;
    base[ir::target::matched] = clamp_to<std::uint16_t>(tr.spheres_matched);
    base[ir::target::used] = clamp_to<std::uint16_t>(tr.spheres_used);
    base[ir::target::used_bits] = used;
    const auto f = [&](std::uint16_t off, double v) { put_f32(base + off, static_cast<float>(v), order); };
    if (tr.valid) {
      const auto q = tr.pose.quaternion();
      const auto e = tr.pose.euler_zyx_deg();
      const cv::Vec3d st = tr.pose.sigma_translation_mm(), sr = tr.pose.sigma_rotation_deg();
      for (int k = 0; k < 3; ++k) {
        f(static_cast<std::uint16_t>(ir::target::position + 2 * k), tr.pose.translation_mm[k]);
        f(static_cast<std::uint16_t>(ir::target::euler_zyx + 2 * k), e[static_cast<std::size_t>(k)]);
        f(static_cast<std::uint16_t>(ir::target::sigma_position + 2 * k), st[k]);
        f(static_cast<std::uint16_t>(ir::target::sigma_rotation + 2 * k), sr[k]);
      }
      for (int k = 0; k < 4; ++k)
        f(static_cast<std::uint16_t>(ir::target::quaternion + 2 * k), q[static_cast<std::size_t>(k)]);
      f(ir::target::rms, tr.rms_mm);
    }
    if (std::isfinite(tr.running_scale_error_ppm)) {
      f(ir::target::scale_error, tr.running_scale_error_ppm);
      f(ir::target::scale_sigma, tr.running_scale_sigma_ppm);
    }

    // The same target in the robot base frame: served only when its pose is
    // valid and a registration is loaded (valid bit), NaN otherwise.
    namespace bt = ir::base_target;
    std::uint16_t* bb = &b[kBaseTargetBase + kBaseTargetStride * t];
    put_u32(bb + bt::seq_begin, seq);
    put_u32(bb + bt::seq_end, seq);
    const bool base_valid = m.base_frame && tr.valid && tr.base_valid;
    bb[bt::flags] = static_cast<std::uint16_t>(bit(base_target_bit::configured) |
                                               (m.base_frame ? bit(base_target_bit::registered) : 0) |
                                               (base_valid ? bit(base_target_bit::valid) : 0));
    if (base_valid) {
      const TargetPose& p = tr.pose_base;
      const auto g = [&](std::uint16_t off, double v) { put_f32(bb + off, static_cast<float>(v), order); };
      const auto q = p.quaternion();
      const auto e = p.euler_zyx_deg();
      const cv::Vec3d st = p.sigma_translation_mm(), sr = p.sigma_rotation_deg();
      for (int k = 0; k < 3; ++k) {
        g(static_cast<std::uint16_t>(bt::position + 2 * k), p.translation_mm[k]);
        g(static_cast<std::uint16_t>(bt::euler_zyx + 2 * k), e[static_cast<std::size_t>(k)]);
        g(static_cast<std::uint16_t>(bt::sigma_position + 2 * k), st[k]);
        g(static_cast<std::uint16_t>(bt::sigma_rotation + 2 * k), sr[k]);
      }
      for (int k = 0; k < 4; ++k) g(static_cast<std::uint16_t>(bt::quaternion + 2 * k), q[static_cast<std::size_t>(k)]);
    }
  }
}

}  // namespace

void encode_result(const PublishedResult* r, std::span<const std::pair<int, int>> pairs, FloatWordOrder order,
                   RegisterBlock& b) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::uint16_t status = b[ir::status], error = b[ir::error_code];
  const std::uint16_t hb0 = b[ir::heartbeat], hb1 = b[ir::heartbeat + 1];
  b.fill(0);
  b[ir::status] = status, b[ir::error_code] = error, b[ir::heartbeat] = hb0, b[ir::heartbeat + 1] = hb1;
  b[ir::magic] = kMagic;
  b[ir::map_version] = kMapVersion;
  b[ir::word_order] = static_cast<std::uint16_t>(order);
  for (int i = 0; i < kMaxSpheres; ++i)
    for (int k = 0; k < 4; ++k) put_f32(&b[ir::spheres + ir::kSphereStride * i + 2 * k], nan, order);
  for (int j = 0; j < kMaxDistances; ++j) put_f32(&b[ir::distances + 2 * j], nan, order);
  for (int i = 0; i < kMaxSpheres; ++i) put_f32(&b[ir::sphere_sigma + 2 * i], nan, order);
  for (int t = 0; t < kMaxTargets; ++t)
    for (std::uint16_t k = ir::target::position; k < ir::target::reserved; k += 2)
      put_f32(&b[kTargetBase + kTargetStride * t + k], nan, order);
  for (int i = 0; i < kMaxSpheres * ir::kBaseStride / 2; ++i) put_f32(&b[ir::base_spheres + 2 * i], nan, order);
  for (int t = 0; t < kMaxTargets; ++t)
    for (std::uint16_t k = ir::base_target::position; k < ir::base_target::reserved_end; k += 2)
      put_f32(&b[kBaseTargetBase + kBaseTargetStride * t + k], nan, order);
  if (!r) return;

  const Measurement& m = r->measurement;
  const auto seq = static_cast<std::uint32_t>(r->result_seq);
  put_u32(&b[ir::seq_begin], seq);
  put_u32(&b[ir::seq_end], seq);
  put_u32(&b[ir::sigma_seq_begin], seq);
  put_u32(&b[ir::sigma_seq_end], seq);
  put_u32(&b[ir::base_seq_begin], seq);
  put_u32(&b[ir::base_seq_end], seq);
  b[ir::base_flags] = m.base_frame ? 1 : 0;
  put_u32(&b[ir::frame_counter], static_cast<std::uint32_t>(m.frame.source_frame_id));
  put_u64(&b[ir::timestamp_us], static_cast<std::uint64_t>(std::max<std::int64_t>(0, m.frame.t_realtime_ns / 1000)));
  put_u32(&b[ir::latency_us], clamp_to<std::uint32_t>(r->latency_us));
  b[ir::n_spheres] = clamp_to<std::uint16_t>(static_cast<std::int64_t>(m.spheres.size()));
  b[ir::trigger_tag] = m.trigger_tag;

  std::uint16_t valid = 0;
  for (int i = 0; i < kMaxSpheres; ++i) {
    const SphereResult* s = slot(m, i);
    if (!s) continue;
    std::uint16_t* base = &b[ir::spheres + ir::kSphereStride * i];
    if (s->valid) {
      valid = static_cast<std::uint16_t>(valid | (1u << i));
      for (int k = 0; k < 3; ++k) put_f32(base + 2 * k, static_cast<float>(s->position_mm[k]), order);
      if (std::isfinite(s->sigma_3d_mm))
        put_f32(&b[ir::sphere_sigma + 2 * i], static_cast<float>(s->sigma_3d_mm), order);
      if (m.base_frame && std::isfinite(s->position_base_mm[0])) {
        std::uint16_t* bb = &b[ir::base_spheres + ir::kBaseStride * i];
        for (int k = 0; k < 3; ++k) put_f32(bb + 2 * k, static_cast<float>(s->position_base_mm[k]), order);
        if (std::isfinite(s->sigma_base_3d_mm)) put_f32(bb + 6, static_cast<float>(s->sigma_base_3d_mm), order);
      }
    }
    // The fit residual is served for rejected spheres too: it often says why.
    if (std::isfinite(s->fit_rms_px) && (s->valid || s->edge_points > 0))
      put_f32(base + 6, static_cast<float>(s->fit_rms_px), order);
  }
  b[ir::valid_bits] = valid;

  std::uint16_t n_dist = 0;
  for (std::size_t j = 0; j < pairs.size() && j < static_cast<std::size_t>(kMaxDistances); ++j) {
    const auto [ia, ib] = pairs[j];
    const SphereResult* a = slot(m, ia);
    const SphereResult* c = slot(m, ib);
    if (!a || !c || !a->valid || !c->valid) continue;
    double d = cv::norm(a->position_mm - c->position_mm);
    const int lo = std::min(ia, ib), hi = std::max(ia, ib);
    for (const auto& sd : m.distances)
      if (sd.a == lo && sd.b == hi) d = sd.d_mm;
    put_f32(&b[ir::distances + 2 * j], static_cast<float>(d), order);
    ++n_dist;
  }
  b[ir::n_distances] = n_dist;
  encode_targets(m, seq, order, b);
}

}  // namespace sphered::modbus
