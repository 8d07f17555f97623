#include "io/jsonl.hpp"

#include <cmath>
#include <cstdio>
#include <ctime>
#include <initializer_list>
#include <random>
#include <string>
#include <vector>

#include "sphered/version.hpp"

namespace sphered {

namespace {

// Length of the well-formed UTF-8 sequence at s[i] (RFC 3629: no overlong
// forms, no surrogates, nothing above U+10FFFF), 0 if it is not one.
std::size_t utf8_sequence_length(const std::string& s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  std::size_t n;
  unsigned char lo = 0x80, hi = 0xBF;  // allowed range of the second byte
  if (c < 0x80) return 1;
  if (c >= 0xC2 && c <= 0xDF)
    n = 2;
  else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;  // U+D800..DFFF are surrogates
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  if (b(i + 1) < lo || b(i + 1) > hi) return 0;
  for (std::size_t k = 2; k < n; ++k)
    if ((b(i + k) & 0xC0) != 0x80) return 0;
  return n;
}

// Strings are written as valid UTF-8 JSON whatever the bytes: a byte that does
// not start a well-formed UTF-8 sequence (e.g. a Latin-1 file name) becomes
// U+FFFD, so one bad name can never make a line unparsable.
void append_escaped(std::string& out, const std::string& s) {
  out += '"';
  for (std::size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x80) {
      const std::size_t n = utf8_sequence_length(s, i);
      if (n == 0) {
        out += "\\ufffd";
        ++i;
      } else {
        out.append(s, i, n);
        i += n;
      }
      continue;
    }
    ++i;
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  out += '"';
}

// Fixed decimals keep lines stable and diffable; 6 decimals is 1 nm / 1e-6 px,
// well below anything sphered resolves. Non-finite values become null (JSON has
// no NaN).
void append_number(std::string& out, double v, int decimals = 6) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  out += buf;
}

// One JSON object being written into `out`: keys in call order, the comma
// before every key but the first. Every object of a line, nested or not, is
// one of these, so the separators cannot go wrong in one place only.
struct Obj {
  std::string& out;
  bool first = true;
  explicit Obj(std::string& o) : out(o) { out += '{'; }
  void key(const char* k) {
    if (!first) out += ", ";
    first = false;
    out += '"';
    out += k;
    out += "\": ";
  }
  void num(const char* k, double v, int dec = 6) {
    key(k);
    append_number(out, v, dec);
  }
  void integer(const char* k, long long v) {
    key(k);
    out += std::to_string(v);
  }
  void str(const char* k, const std::string& v) {
    key(k);
    append_escaped(out, v);
  }
  void boolean(const char* k, bool v) {
    key(k);
    out += v ? "true" : "false";
  }
  void close() { out += '}'; }

  // A nested object under `k`, filled by fill(Obj&): the one place that opens
  // and closes a child, whatever the child holds.
  template <class Fill>
  void object(const char* k, Fill fill) {
    key(k);
    Obj child(out);
    fill(child);
    child.close();
  }
  // The vectors, sigmas and angles of a line are all flat objects of numbers;
  // naming each field with its decimals keeps the format of each one visible.
  struct Field {
    const char* name;
    double v;
    int dec = 6;
  };
  void numbers(const char* k, std::initializer_list<Field> fields) {
    object(k, [&](Obj& o) {
      for (const Field& f : fields) o.num(f.name, f.v, f.dec);
    });
  }
  void xyz(const char* k, const cv::Vec3d& v) { numbers(k, {{"x", v[0]}, {"y", v[1]}, {"z", v[2]}}); }
  // An array of objects under `k`, one per item, filled by fill(Obj&, item):
  // spheres, distances, targets and a target's spheres share this shape.
  template <class Items, class Fill>
  void array(const char* k, const Items& items, Fill fill) {
    key(k);
    out += '[';
    bool first_item = true;
    for (const auto& item : items) {
      if (!first_item) out += ", ";
      first_item = false;
      Obj element(out);
      fill(element, item);
      element.close();
    }
    out += ']';
  }
};

// The keys that say which line, frame, run and build this is: what a reader
// needs to trace a line back to its source before looking at any result.
void append_header(Obj& o, const Measurement& m, std::uint64_t seq) {
  o.integer("seq", static_cast<long long>(seq));
  o.str("time", utc_timestamp(m.frame.t_realtime_ns));
  if (!m.frame.name.empty()) o.str("frame", m.frame.name);
  o.integer("frame_id", static_cast<long long>(m.frame.source_frame_id));
  o.integer("frame_seq", static_cast<long long>(m.frame.sequence));
  o.str("run_id", process_run_id());
  o.str("version", kVersion);
  o.str("status", to_string(m.status));
  if (m.status == MeasureStatus::error) o.str("error", m.error);
}

// One sphere. The positions and their sigmas only for a valid sphere (an
// invalid one has only its image-side evidence and the reason); the base
// frame only when registration: filled it.
void append_sphere(Obj& so, const SphereResult& s, const std::vector<TargetResult>& targets) {
  so.integer("id", s.id);
  so.boolean("valid", s.valid);
  if (s.target >= 0 && static_cast<std::size_t>(s.target) < targets.size()) {
    so.str("target", targets[static_cast<std::size_t>(s.target)].name);
    so.integer("target_sphere", s.target_sphere);
  }
  if (!s.valid) so.str("reason", s.reason);
  so.numbers("ellipse", {{"cx", s.ellipse.cx},
                         {"cy", s.ellipse.cy},
                         {"a", s.ellipse.a},
                         {"b", s.ellipse.b},
                         {"angle_deg", s.ellipse.angle_deg, 4}});
  so.numbers("center_px", {{"u", s.center_px.x}, {"v", s.center_px.y}});
  if (s.valid) {
    so.xyz("position_mm", s.position_mm);
    // 1 sigma of center_px and position_mm (docs/accuracy.md).
    so.numbers("sigma_px", {{"u", s.sigma_px.x}, {"v", s.sigma_px.y}});
    so.xyz("sigma_mm", s.sigma_mm);
  }
  if (s.free_rim < 1) so.num("free_rim", s.free_rim, 3);
  if (s.valid && std::isfinite(s.position_base_mm[0])) {
    // Robot base frame, with registration: configured (docs/registration.md).
    so.xyz("position_base_mm", s.position_base_mm);
    so.xyz("sigma_base_mm", s.sigma_base_mm);
  }
  so.integer("edge_points", s.edge_points);
  so.num("fit_rms_px", s.fit_rms_px);
  so.num("edge_width_px", s.edge_width_px, 4);
}

// A target's pose in one frame: keys position<sfx>_mm, quaternion<sfx>,
// euler_zyx<sfx>_deg, sigma<sfx> (sfx "" = camera, "_base" = robot base). One
// function for both frames, so the base-frame keys can never drift from the
// camera frame's.
void append_target_pose(Obj& to, const TargetResult& t, const TargetPose& p, const std::string& sfx) {
  to.xyz(("position" + sfx + "_mm").c_str(), p.translation_mm);
  const auto q = p.quaternion();
  to.numbers(("quaternion" + sfx).c_str(), {{"w", q[0], 9}, {"x", q[1], 9}, {"y", q[2], 9}, {"z", q[3], 9}});
  const auto e = p.euler_zyx_deg();
  to.numbers(("euler_zyx" + sfx + "_deg").c_str(), {{"rz", e[0]}, {"ry", e[1]}, {"rx", e[2]}});
  if (sfx.empty()) to.num("rms_mm", t.rms_mm);
  to.object(("sigma" + sfx).c_str(), [&](Obj& so) {
    so.xyz("position_mm", p.sigma_translation_mm());
    so.xyz("rotation_deg", p.sigma_rotation_deg());
  });
}

// One of a target's spheres: which frame sphere it matched and how well it
// fits the posed nominal (the residual only where it was matched).
void append_target_sphere(Obj& so, const TargetSphereMatch& s) {
  so.integer("id", s.id);
  so.boolean("used", s.used);
  if (s.outlier) so.boolean("outlier", true);
  if (s.used || s.outlier) {
    so.num("residual_mm", cv::norm(s.residual_mm));
    so.num("residual_sigma", s.residual_sigma, 3);
  }
}

// targets: one object per configured target (docs/targets.md). The pose and
// its sigma only when valid; the frame's scale error whenever distances were
// measured.
void append_target(Obj& to, const TargetResult& t) {
  to.str("name", t.name);
  to.boolean("valid", t.valid);
  if (!t.reason.empty()) to.str("reason", t.reason);
  to.integer("spheres_matched", t.spheres_matched);
  to.integer("spheres_used", t.spheres_used);
  if (t.valid) append_target_pose(to, t, t.pose, "");
  // Robot base frame: only with registration: configured (docs/registration.md).
  if (t.valid && t.base_valid) append_target_pose(to, t, t.pose_base, "_base");
  to.array("spheres", t.spheres, append_target_sphere);
  to.num("scale_error_ppm", t.scale_error_ppm, 1);
  to.num("running_scale_error_ppm", t.running_scale_error_ppm, 1);
  to.num("running_scale_sigma_ppm", t.running_scale_sigma_ppm, 1);
  to.boolean("scale_alarm", t.scale_alarm);
}

}  // namespace

std::string utc_timestamp(std::int64_t realtime_ns) {
  std::int64_t sec = realtime_ns / 1'000'000'000;
  std::int64_t us = (realtime_ns % 1'000'000'000) / 1000;
  if (us < 0) us += 1'000'000, --sec;
  const std::time_t t = static_cast<std::time_t>(sec);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[96];  // room for any int fields (gcc's -Wformat-truncation counts the worst case)
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%06lldZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<long long>(us));
  return buf;
}

const std::string& process_run_id() {
  // A random (version 4) UUID, drawn once per process: lines of one run share
  // it, a restart gets a new one. Not secret, only unique.
  static const std::string id = [] {
    std::random_device rd;
    unsigned char b[16];
    for (int i = 0; i < 16; i += 4) {
      const unsigned v = rd();
      for (int k = 0; k < 4; ++k) b[i + k] = static_cast<unsigned char>(v >> (8 * k));
    }
    b[6] = static_cast<unsigned char>((b[6] & 0x0F) | 0x40);
    b[8] = static_cast<unsigned char>((b[8] & 0x3F) | 0x80);
    char buf[40];
    std::snprintf(buf, sizeof buf, "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x", b[0], b[1],
                  b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12], b[13], b[14], b[15]);
    return std::string(buf);
  }();
  return id;
}

std::string to_json_line(const Measurement& m) { return to_json_line(m, m.frame.sequence); }

std::string to_json_line(const Measurement& m, std::uint64_t seq) {
  std::string out;
  out.reserve(640 + 400 * m.spheres.size());
  Obj o(out);
  append_header(o, m, seq);
  o.array("spheres", m.spheres, [&](Obj& so, const SphereResult& s) { append_sphere(so, s, m.targets); });
  o.array("distances_mm", m.distances, [](Obj& d, const SphereDistance& x) {
    d.integer("a", x.a);
    d.integer("b", x.b);
    d.num("d", x.d_mm);
  });
  if (!m.targets.empty()) o.array("targets", m.targets, append_target);
  if (m.trigger_tag) o.integer("trigger_tag", m.trigger_tag);
  o.numbers("timing_ms", {{"total", m.total_ms, 3}});
  o.close();
  return out;
}

}  // namespace sphered
