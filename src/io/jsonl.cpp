#include "io/jsonl.hpp"

#include <cmath>
#include <cstdio>
#include <ctime>
#include <random>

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
};

// targets: one object per configured target (docs/targets.md). The pose and
// its sigma only when valid; the frame's scale error whenever distances were
// measured.
void append_targets(Obj& o, std::string& out, const Measurement& m) {
  o.key("targets");
  out += '[';
  for (std::size_t i = 0; i < m.targets.size(); ++i) {
    const TargetResult& t = m.targets[i];
    if (i) out += ", ";
    Obj to(out);
    to.str("name", t.name);
    to.boolean("valid", t.valid);
    if (!t.reason.empty()) to.str("reason", t.reason);
    to.integer("spheres_matched", t.spheres_matched);
    to.integer("spheres_used", t.spheres_used);
    // The pose in one frame: keys position<sfx>_mm, quaternion<sfx>,
    // euler_zyx<sfx>_deg, sigma<sfx> (sfx "" = camera, "_base" = robot base).
    const auto pose = [&](const TargetPose& p, const std::string& sfx) {
      const auto xyz = [&](Obj& parent, const std::string& k, const cv::Vec3d& v) {
        parent.key(k.c_str());
        Obj o3(out);
        o3.num("x", v[0]);
        o3.num("y", v[1]);
        o3.num("z", v[2]);
        o3.close();
      };
      xyz(to, "position" + sfx + "_mm", p.translation_mm);
      const auto q = p.quaternion();
      to.key(("quaternion" + sfx).c_str());
      {
        Obj qo(out);
        qo.num("w", q[0], 9);
        qo.num("x", q[1], 9);
        qo.num("y", q[2], 9);
        qo.num("z", q[3], 9);
        qo.close();
      }
      const auto e = p.euler_zyx_deg();
      to.key(("euler_zyx" + sfx + "_deg").c_str());
      {
        Obj eo(out);
        eo.num("rz", e[0]);
        eo.num("ry", e[1]);
        eo.num("rx", e[2]);
        eo.close();
      }
      if (sfx.empty()) to.num("rms_mm", t.rms_mm);
      to.key(("sigma" + sfx).c_str());
      Obj so(out);
      xyz(so, "position_mm", p.sigma_translation_mm());
      xyz(so, "rotation_deg", p.sigma_rotation_deg());
      so.close();
    };
    if (t.valid) pose(t.pose, "");
    // Robot base frame: only with registration: configured (docs/registration.md).
    if (t.valid && t.base_valid) pose(t.pose_base, "_base");
    to.key("spheres");
    out += '[';
    for (std::size_t k = 0; k < t.spheres.size(); ++k) {
      const TargetSphereMatch& s = t.spheres[k];
      if (k) out += ", ";
      Obj so(out);
      so.integer("id", s.id);
      so.boolean("used", s.used);
      if (s.outlier) so.boolean("outlier", true);
      if (s.used || s.outlier) {
        so.num("residual_mm", cv::norm(s.residual_mm));
        so.num("residual_sigma", s.residual_sigma, 3);
      }
      so.close();
    }
    out += ']';
    to.num("scale_error_ppm", t.scale_error_ppm, 1);
    to.num("running_scale_error_ppm", t.running_scale_error_ppm, 1);
    to.num("running_scale_sigma_ppm", t.running_scale_sigma_ppm, 1);
    to.boolean("scale_alarm", t.scale_alarm);
    to.close();
  }
  out += ']';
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
  o.integer("seq", static_cast<long long>(seq));
  o.str("time", utc_timestamp(m.frame.t_realtime_ns));
  if (!m.frame.name.empty()) o.str("frame", m.frame.name);
  o.integer("frame_id", static_cast<long long>(m.frame.source_frame_id));
  o.integer("frame_seq", static_cast<long long>(m.frame.sequence));
  o.str("run_id", process_run_id());
  o.str("version", kVersion);
  o.str("status", to_string(m.status));
  if (m.status == MeasureStatus::error) o.str("error", m.error);
  o.key("spheres");
  out += '[';
  for (std::size_t i = 0; i < m.spheres.size(); ++i) {
    const SphereResult& s = m.spheres[i];
    if (i) out += ", ";
    Obj so(out);
    so.integer("id", s.id);
    so.boolean("valid", s.valid);
    if (s.target >= 0 && static_cast<std::size_t>(s.target) < m.targets.size()) {
      so.str("target", m.targets[static_cast<std::size_t>(s.target)].name);
      so.integer("target_sphere", s.target_sphere);
    }
    if (!s.valid) so.str("reason", s.reason);
    so.key("ellipse");
    {
      Obj e(out);
      e.num("cx", s.ellipse.cx);
      e.num("cy", s.ellipse.cy);
      e.num("a", s.ellipse.a);
      e.num("b", s.ellipse.b);
      e.num("angle_deg", s.ellipse.angle_deg, 4);
      e.close();
    }
    so.key("center_px");
    {
      Obj c(out);
      c.num("u", s.center_px.x);
      c.num("v", s.center_px.y);
      c.close();
    }
    if (s.valid) {
      so.key("position_mm");
      Obj p(out);
      p.num("x", s.position_mm[0]);
      p.num("y", s.position_mm[1]);
      p.num("z", s.position_mm[2]);
      p.close();
      // 1 sigma of center_px and position_mm (docs/accuracy.md).
      so.key("sigma_px");
      Obj sp(out);
      sp.num("u", s.sigma_px.x);
      sp.num("v", s.sigma_px.y);
      sp.close();
      so.key("sigma_mm");
      Obj sm(out);
      sm.num("x", s.sigma_mm[0]);
      sm.num("y", s.sigma_mm[1]);
      sm.num("z", s.sigma_mm[2]);
      sm.close();
    }
    if (s.free_rim < 1) so.num("free_rim", s.free_rim, 3);
    if (s.valid && std::isfinite(s.position_base_mm[0])) {
      // Robot base frame, with registration: configured (docs/registration.md).
      so.key("position_base_mm");
      Obj pb(out);
      pb.num("x", s.position_base_mm[0]);
      pb.num("y", s.position_base_mm[1]);
      pb.num("z", s.position_base_mm[2]);
      pb.close();
      so.key("sigma_base_mm");
      Obj sb(out);
      sb.num("x", s.sigma_base_mm[0]);
      sb.num("y", s.sigma_base_mm[1]);
      sb.num("z", s.sigma_base_mm[2]);
      sb.close();
    }
    so.integer("edge_points", s.edge_points);
    so.num("fit_rms_px", s.fit_rms_px);
    so.num("edge_width_px", s.edge_width_px, 4);
    so.close();
  }
  out += ']';
  o.key("distances_mm");
  out += '[';
  for (std::size_t i = 0; i < m.distances.size(); ++i) {
    if (i) out += ", ";
    Obj d(out);
    d.integer("a", m.distances[i].a);
    d.integer("b", m.distances[i].b);
    d.num("d", m.distances[i].d_mm);
    d.close();
  }
  out += ']';
  if (!m.targets.empty()) append_targets(o, out, m);
  if (m.trigger_tag) o.integer("trigger_tag", m.trigger_tag);
  o.key("timing_ms");
  {
    Obj t(out);
    t.num("total", m.total_ms, 3);
    t.close();
  }
  o.close();
  return out;
}

}  // namespace sphered
