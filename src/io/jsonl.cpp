#include "io/jsonl.hpp"

#include <cmath>
#include <cstdio>

namespace sphered {

namespace {

void append_escaped(std::string& out, const std::string& s) {
  out += '"';
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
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
    if (t.valid) {
      const auto xyz = [&](const char* k, const cv::Vec3d& v) {
        to.key(k);
        Obj p(out);
        p.num("x", v[0]);
        p.num("y", v[1]);
        p.num("z", v[2]);
        p.close();
      };
      xyz("position_mm", t.pose.translation_mm);
      const auto q = t.pose.quaternion();
      to.key("quaternion");
      {
        Obj qo(out);
        qo.num("w", q[0], 9);
        qo.num("x", q[1], 9);
        qo.num("y", q[2], 9);
        qo.num("z", q[3], 9);
        qo.close();
      }
      const auto e = t.pose.euler_zyx_deg();
      to.key("euler_zyx_deg");
      {
        Obj eo(out);
        eo.num("rz", e[0]);
        eo.num("ry", e[1]);
        eo.num("rx", e[2]);
        eo.close();
      }
      to.num("rms_mm", t.rms_mm);
      to.key("sigma");
      {
        Obj so(out);
        const cv::Vec3d st = t.pose.sigma_translation_mm(), sr = t.pose.sigma_rotation_deg();
        so.key("position_mm");
        Obj a(out);
        a.num("x", st[0]);
        a.num("y", st[1]);
        a.num("z", st[2]);
        a.close();
        so.key("rotation_deg");
        Obj b(out);
        b.num("x", sr[0]);
        b.num("y", sr[1]);
        b.num("z", sr[2]);
        b.close();
        so.close();
      }
    }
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

std::string to_json_line(const Measurement& m) {
  std::string out;
  out.reserve(512 + 400 * m.spheres.size());
  Obj o(out);
  o.str("frame", m.frame.name);
  o.integer("seq", static_cast<long long>(m.frame.sequence));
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
