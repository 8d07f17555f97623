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
