#include "annotate/annotate.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace sphered {

namespace {

// BGR colours: chosen to stay distinguishable on a grey image and for the
// common colour-vision deficiencies (green/magenta rather than green/red).
const cv::Scalar kValid(80, 220, 60);
const cv::Scalar kInvalid(220, 60, 230);
const cv::Scalar kEdge(0, 230, 255);
const cv::Scalar kCentre(255, 200, 0);
const cv::Scalar kText(255, 255, 255);
const cv::Scalar kPanel(30, 30, 30);

// Fixed-point text with `digits` decimals and a unit suffix.
std::string fmt(int digits, double v, const char* unit = "") {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f%s", digits, v, unit);
  return b;
}

// Undistorted pixel -> distorted (raw frame) pixel.
cv::Point2d to_raw(const CameraModel* cam, cv::Point2d p) {
  if (!cam || !cam->has_distortion()) return p;
  return cam->distort_normalized(cam->normalized_from_pixel(p));  // distort_normalized returns pixels
}

std::vector<cv::Point> ellipse_polyline(const Ellipse& e, bool undistorted, const CameraModel* cam, double s) {
  std::vector<cv::Point> pts;
  const int n = 180;
  pts.reserve(n);
  const double th = e.angle_deg * CV_PI / 180, ct = std::cos(th), st = std::sin(th);
  for (int i = 0; i < n; ++i) {
    const double t = 2 * CV_PI * i / n;
    const double x = e.a * std::cos(t), y = e.b * std::sin(t);
    cv::Point2d p{e.cx + ct * x - st * y, e.cy + st * x + ct * y};
    if (undistorted) p = to_raw(cam, p);
    // Sub-pixel drawing (shift 4): the ellipse is as exact as the fit on a downscaled image.
    pts.emplace_back(cvRound(p.x * s * 16), cvRound(p.y * s * 16));
  }
  return pts;
}

void text_with_bg(cv::Mat& img, const std::string& t, cv::Point org, double fs, const cv::Scalar& colour, int th) {
  int base = 0;
  const cv::Size sz = cv::getTextSize(t, cv::FONT_HERSHEY_SIMPLEX, fs, th, &base);
  org.x = std::clamp(org.x, 0, std::max(0, img.cols - sz.width));
  org.y = std::clamp(org.y, sz.height + 2, std::max(sz.height + 2, img.rows - base - 2));
  cv::rectangle(img, {org.x - 2, org.y - sz.height - 2}, {org.x + sz.width + 2, org.y + base + 2}, kPanel, cv::FILLED);
  cv::putText(img, t, org, cv::FONT_HERSHEY_SIMPLEX, fs, colour, th, cv::LINE_AA);
}

// The output image and the sizes every drawing step scales by, fixed once per
// frame so that all of the overlay agrees on one scale.
struct Canvas {
  cv::Mat img;
  double s = 1;   // output pixels per frame pixel
  double fs = 1;  // font scale
  int th = 1;     // line thickness
  int dot = 1;    // edge point diameter
};

// The overlay is drawn at the output resolution on a colour copy of the
// frame, already scaled, so text stays legible and a small image costs little;
// without a usable frame a black stand-in of the camera's size still carries
// the status line.
Canvas make_canvas(const cv::Mat& gray, const CameraModel* camera, int width) {
  cv::Size full = gray.size();
  if (gray.empty()) full = camera && camera->image_size ? *camera->image_size : cv::Size(640, 480);
  Canvas c;
  c.s = width > 0 ? static_cast<double>(width) / full.width : 1.0;
  const cv::Size out_size(std::max(1, cvRound(full.width * c.s)), std::max(1, cvRound(full.height * c.s)));
  if (gray.empty() || gray.type() != CV_8UC1) {
    c.img = cv::Mat(out_size, CV_8UC3, cv::Scalar(0, 0, 0));
  } else {
    cv::Mat small;
    if (out_size == gray.size())
      small = gray;
    else
      cv::resize(gray, small, out_size, 0, 0, cv::INTER_AREA);
    cv::cvtColor(small, c.img, cv::COLOR_GRAY2BGR);
  }
  // Text and lines scale with the output, legible from 640 px to 5 MP.
  c.fs = std::max(0.45, c.img.cols / 1800.0);
  c.th = std::max(1, cvRound(c.img.cols / 1300.0));
  c.dot = std::max(1, cvRound(c.img.cols / 1500.0));
  return c;
}

// The sphere's outline: the searched region marks a rejected blob even when
// its circle is tiny, and the ellipse is what the fit (or the segmentation)
// saw, mapped back onto the raw frame.
void draw_outline(Canvas& canvas, const SphereResult& r, const CameraModel* camera, bool fit,
                  const cv::Scalar& colour) {
  if (!fit || !r.valid) {
    const cv::Rect roi(cvRound(r.roi.x * canvas.s), cvRound(r.roi.y * canvas.s), cvRound(r.roi.width * canvas.s),
                       cvRound(r.roi.height * canvas.s));
    cv::rectangle(canvas.img, roi, colour, canvas.th, cv::LINE_AA);
  }
  const std::vector<cv::Point> poly = ellipse_polyline(r.ellipse, fit, camera, canvas.s);
  cv::polylines(canvas.img, poly, true, colour, canvas.th, cv::LINE_AA, 4);
}

// Drawn over the ellipse: where the points leave the curve is what a reader
// looks for. Single pixels when a dot would be one pixel anyway (outputs
// narrower than about 2250 px), which is cheaper than drawing circles.
void draw_edge_points(Canvas& canvas, const SphereResult& r) {
  for (const cv::Point2f& p : r.edge_px) {
    const cv::Point q(cvRound(static_cast<double>(p.x) * canvas.s), cvRound(static_cast<double>(p.y) * canvas.s));
    if (canvas.dot <= 1) {
      if (q.x >= 0 && q.y >= 0 && q.x < canvas.img.cols && q.y < canvas.img.rows)
        canvas.img.at<cv::Vec3b>(q) = {0, 230, 255};
    } else {
      cv::circle(canvas.img, q, canvas.dot / 2, kEdge, cv::FILLED);
    }
  }
}

// The id, verdict and the numbers a reader checks first, above the sphere;
// below it the rest of the result, or why it was rejected.
void draw_labels(Canvas& canvas, const SphereResult& r, cv::Point2d c, const cv::Scalar& colour) {
  const double s = canvas.s, fs = canvas.fs;
  std::string label = "#" + std::to_string(r.id) + (r.valid ? " valid" : " INVALID");
  if (r.valid) {
    const auto sg = sphere_sigma_mm(r);
    label += "  z " + fmt(2, r.position_mm[2], " mm");
    label += sg ? "  sigma " + fmt(4, *sg, " mm") : "  sigma n/a";
  }
  const double ry = std::max(r.ellipse.a, r.ellipse.b) * s;
  text_with_bg(canvas.img, label, {cvRound(c.x * s - ry), cvRound(c.y * s - ry - 8 * fs)}, fs, colour, canvas.th);
  if (r.valid) {
    text_with_bg(canvas.img,
                 "x " + fmt(2, r.position_mm[0]) + "  y " + fmt(2, r.position_mm[1]) + "  rms " +
                     fmt(3, r.fit_rms_px, " px") + "  " + std::to_string(r.edge_points) + " pts",
                 {cvRound(c.x * s - ry), cvRound(c.y * s + ry + 24 * fs)}, fs * 0.8, kText, canvas.th);
  } else {
    text_with_bg(canvas.img, r.reason.empty() ? std::string("rejected") : r.reason,
                 {cvRound(c.x * s - ry), cvRound(c.y * s + ry + 24 * fs)}, fs * 0.8, kInvalid, canvas.th);
  }
}

// One sphere's overlay, in the order that keeps the centre marker and the
// labels on top of the outline and the edge points.
void draw_sphere(Canvas& canvas, const SphereResult& r, const CameraModel* camera, bool edge_points) {
  const cv::Scalar colour = r.valid ? kValid : kInvalid;
  const bool fit = r.fitted();  // else the segmentation's circle, in raw-frame pixels
  draw_outline(canvas, r, camera, fit, colour);
  if (edge_points) draw_edge_points(canvas, r);
  const cv::Point2d c = to_raw(fit ? camera : nullptr, r.center_px);
  const cv::Point cc(cvRound(c.x * canvas.s), cvRound(c.y * canvas.s));
  const int arm = std::max(11, cvRound(24 * canvas.fs));
  cv::drawMarker(canvas.img, cc, kCentre, cv::MARKER_CROSS, arm, canvas.th, cv::LINE_AA);
  draw_labels(canvas, r, c, colour);
}

// A saved or served image must say which frame it is and how it went without
// its JSON line beside it: the status line across the top.
void draw_status_bar(Canvas& canvas, const Measurement& m) {
  const double fs = canvas.fs;
  const int bar = cvRound(34 * fs);
  cv::rectangle(canvas.img, {0, 0}, {canvas.img.cols, bar}, kPanel, cv::FILLED);
  const cv::Scalar status_colour = m.status == MeasureStatus::error ? kInvalid : kText;
  cv::putText(canvas.img, frame_status_line(m), {cvRound(6 * fs), cvRound(24 * fs)}, cv::FONT_HERSHEY_SIMPLEX, fs * 0.8,
              status_colour, canvas.th, cv::LINE_AA);
}

// The colours are the only key to the marks: the legend, bottom left, for a
// reader who has not seen the docs.
void draw_legend(Canvas& canvas) {
  struct Item {
    cv::Scalar c;
    const char* t;
    int kind;  // 0 line, 1 dot, 2 cross, 3 box
  };
  const Item items[] = {{kValid, "valid sphere: fitted ellipse", 0},
                        {kInvalid, "invalid / rejected blob: region and reason", 3},
                        {kEdge, "accepted edge points", 1},
                        {kCentre, "corrected sphere centre", 2}};
  cv::Mat& out = canvas.img;
  const double fs = canvas.fs;
  const int th = canvas.th, dot = canvas.dot;
  const int line = cvRound(26 * fs);
  const int h = line * 4 + cvRound(10 * fs);
  const int w = cvRound(470 * fs);
  const cv::Point o0(cvRound(8 * fs), out.rows - h - cvRound(8 * fs));
  cv::rectangle(out, o0, o0 + cv::Point(w, h), kPanel, cv::FILLED);
  for (int i = 0; i < 4; ++i) {
    const cv::Point p = o0 + cv::Point(cvRound(10 * fs), cvRound(8 * fs) + line * i + line / 2);
    const int k = cvRound(10 * fs);
    switch (items[i].kind) {
      case 0: cv::line(out, p + cv::Point(-k / 2, 0), p + cv::Point(k * 2, 0), items[i].c, th + 1); break;
      case 1: cv::circle(out, p + cv::Point(k / 2, 0), std::max(2, dot + 1), items[i].c, cv::FILLED); break;
      case 2: cv::drawMarker(out, p + cv::Point(k / 2, 0), items[i].c, cv::MARKER_CROSS, k * 2, th); break;
      default: cv::rectangle(out, p + cv::Point(-k / 2, -k / 2), p + cv::Point(k * 2, k / 2), items[i].c, th); break;
    }
    cv::putText(out, items[i].t, p + cv::Point(k * 3, cvRound(7 * fs)), cv::FONT_HERSHEY_SIMPLEX, fs * 0.7, kText, th,
                cv::LINE_AA);
  }
}

}  // namespace

std::optional<double> sphere_sigma_mm(const SphereResult& r) {
  // The 3D 1 sigma the pipeline reports (NaN for a sphere rejected before it was computed).
  if (std::isfinite(r.sigma_3d_mm)) return r.sigma_3d_mm;
  return std::nullopt;
}

std::string frame_status_line(const Measurement& m) {
  int valid = 0;
  for (const auto& s : m.spheres) valid += s.valid ? 1 : 0;
  std::string t = "frame " + std::to_string(m.frame.sequence);
  if (!m.frame.name.empty()) t += " (" + m.frame.name + ")";
  t += "  status " + std::string(to_string(m.status));
  t += "  spheres " + std::to_string(valid) + "/" + std::to_string(m.spheres.size()) + " valid";
  t += "  " + fmt(1, m.total_ms, " ms");
  if (m.trigger_tag) t += "  trigger " + std::to_string(m.trigger_tag);
  if (!m.error.empty()) t += "  error: " + m.error;
  return t;
}

cv::Mat annotate_frame(const cv::Mat& gray, const Measurement& m, const CameraModel* camera, const AnnotateOptions& o) {
  Canvas c = make_canvas(gray, camera, o.width);
  for (const SphereResult& r : m.spheres) draw_sphere(c, r, camera, o.edge_points);
  draw_status_bar(c, m);
  if (o.legend) draw_legend(c);
  return c.img;
}

}  // namespace sphered
