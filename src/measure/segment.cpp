#include "measure/segment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <utility>

#include <opencv2/imgproc.hpp>

namespace sphered {

const char* to_string(Polarity p) {
  switch (p) {
    case Polarity::automatic: return "auto";
    case Polarity::bright: return "bright";
    case Polarity::dark: return "dark";
  }
  return "?";
}

namespace {

// Median of a small sample (nth_element on a scratch copy).
double median_of(std::vector<std::uint8_t>& v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Local grey levels of a blob from a full-resolution ROI: the background is the
// median of the ROI's outer ring (outside the blob by construction of the ROI),
// the sphere level the median of a disc of half the rough radius around the
// centre. Cheap: a few hundred samples, not every pixel.
void estimate_levels(const cv::Mat& gray, Blob& b, double level_fraction) {
  std::vector<std::uint8_t> out, in;
  const cv::Rect r = b.roi;
  const int step = std::max(1, std::min(r.width, r.height) / 64);
  for (int x = r.x; x < r.x + r.width; x += step) {
    out.push_back(gray.at<std::uint8_t>(r.y, x));
    out.push_back(gray.at<std::uint8_t>(r.y + r.height - 1, x));
  }
  for (int y = r.y; y < r.y + r.height; y += step) {
    out.push_back(gray.at<std::uint8_t>(y, r.x));
    out.push_back(gray.at<std::uint8_t>(y, r.x + r.width - 1));
  }
  const double rin = 0.5 * b.radius_px;
  const int istep = std::max(1, static_cast<int>(rin / 12));
  for (double dy = -rin; dy <= rin; dy += istep) {
    for (double dx = -rin; dx <= rin; dx += istep) {
      if (dx * dx + dy * dy > rin * rin) continue;
      const int x = static_cast<int>(std::lround(b.center_px.x + dx));
      const int y = static_cast<int>(std::lround(b.center_px.y + dy));
      if (x >= 0 && y >= 0 && x < gray.cols && y < gray.rows) in.push_back(gray.at<std::uint8_t>(y, x));
    }
  }
  b.level_out = median_of(out);
  b.level_in = median_of(in);
  b.threshold = b.level_out + level_fraction * (b.level_in - b.level_out);
}

cv::Rect padded_roi(cv::Point2d c, double radius, double pad, cv::Size size) {
  const double half = radius + pad;
  cv::Rect r(static_cast<int>(std::floor(c.x - half)), static_cast<int>(std::floor(c.y - half)),
             static_cast<int>(std::ceil(2 * half)) + 1, static_cast<int>(std::ceil(2 * half)) + 1);
  return r & cv::Rect(0, 0, size.width, size.height);
}

// Margin around a blob: enough for the boundary band, the 9x9 Zernike window,
// blur and the background ring used for levels.
double roi_pad(double radius) { return 12.0 + 0.08 * radius; }

bool touches_border(const cv::Rect& tight, cv::Size size, int margin) {
  return tight.x < margin || tight.y < margin || tight.x + tight.width > size.width - margin ||
         tight.y + tight.height > size.height - margin;
}

}  // namespace

std::vector<Blob> segment_frame(const cv::Mat& gray, const SegmentParams& p) {
  std::vector<Blob> blobs;
  if (gray.empty() || gray.type() != CV_8UC1) return blobs;
  const int d = std::max(1, p.decimation);
  cv::Mat small;
  if (d == 1) {
    small = gray;
  } else if ((d & (d - 1)) == 0) {
    // Powers of two as repeated 2x area averages: OpenCV has a vectorised path
    // for exactly 2x (0.4 ms for 4x on 5 MP against 1.7 ms for one 4x resize),
    // and the mean of 2x2 means is the 4x4 mean (up to rounding).
    small = gray;
    for (int k = d; k > 1; k /= 2) {
      cv::Mat half;
      cv::resize(small, half, cv::Size(small.cols / 2, small.rows / 2), 0, 0, cv::INTER_AREA);
      small = half;
    }
    if (small.cols != gray.cols / d || small.rows != gray.rows / d)
      small = small(cv::Rect(0, 0, gray.cols / d, gray.rows / d));
  } else {
    cv::resize(gray, small, cv::Size(gray.cols / d, gray.rows / d), 0, 0, cv::INTER_AREA);
  }

  cv::Mat mask;
  double t = p.threshold;
  if (t < 0) t = cv::threshold(small, mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  else cv::threshold(small, mask, t, 255, cv::THRESH_BINARY);
  bool bright = true;
  if (p.polarity == Polarity::dark) bright = false;
  else if (p.polarity == Polarity::automatic) bright = cv::countNonZero(mask) * 2 < static_cast<int>(mask.total());
  if (!bright) cv::bitwise_not(mask, mask);
  // A median pass removes isolated noise pixels so they do not split or pad blobs.
  cv::medianBlur(mask, mask, 3);

  // Blobs as external contours (8-connected, like 8-connected components):
  // 0.03 ms on the decimated frame against 2 ms for connectedComponentsWithStats.
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  for (const auto& c : contours) {
    const cv::Rect bb = cv::boundingRect(c);
    // Pixel count from the boundary polygon through the pixel centres (Pick's
    // theorem: area + boundary / 2 + 1; holes are not subtracted).
    const double area = cv::contourArea(c) + 0.5 * static_cast<double>(c.size()) + 1;
    const cv::Moments mo = cv::moments(c);
    const cv::Point2d centroid = mo.m00 > 0 ? cv::Point2d(mo.m10 / mo.m00, mo.m01 / mo.m00)
                                            : cv::Point2d(bb.x + 0.5 * (bb.width - 1), bb.y + 0.5 * (bb.height - 1));
    const double radius_small = 0.5 * std::max(bb.width, bb.height);
    const double radius = radius_small * d;
    if (radius < p.min_radius_px || radius > p.max_radius_px) continue;
    const double fill = area / (M_PI * radius_small * radius_small);
    Blob b;
    b.bright = bright;
    b.center_px = {(centroid.x + 0.5) * d - 0.5, (centroid.y + 0.5) * d - 0.5};
    b.radius_px = radius;
    const cv::Rect tight(bb.x * d, bb.y * d, bb.width * d, bb.height * d);
    b.touches_border = touches_border(tight, gray.size(), p.border_margin_px + d);
    // Something spanning the frame is background seen with the wrong polarity
    // (or a lighting failure), never a sphere we could measure.
    if (tight.width >= gray.cols * 9 / 10 || tight.height >= gray.rows * 9 / 10) continue;
    // A blob cut by the border has a low fill; keep it (reported invalid) rather
    // than silently dropping it, but reject genuinely non-round shapes.
    if (!b.touches_border && fill < p.min_fill) continue;
    b.roi = padded_roi(b.center_px, radius, roi_pad(radius) + d, gray.size());
    estimate_levels(gray, b, p.level_fraction);
    blobs.push_back(b);
  }
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.radius_px > b.radius_px; });
  if (static_cast<int>(blobs.size()) > p.max_blobs) blobs.resize(static_cast<std::size_t>(p.max_blobs));
  std::sort(blobs.begin(), blobs.end(), [](const Blob& a, const Blob& b) { return a.center_px.x < b.center_px.x; });
  return blobs;
}

bool may_hold_impulses(const cv::Mat& gray_region) {
  double lo = 0, hi = 0;
  cv::minMaxLoc(gray_region, &lo, &hi);
  return lo == 0 || hi == 255;
}

namespace {

// The external contour of the blob inside its ROI at the blob's own threshold:
// the one enclosing the rough centre, else the largest. Offsets to full image.
bool blob_contour(const cv::Mat& gray, const Blob& blob, std::vector<cv::Point>& contour) {
  // A 3x3 median first where there can be impulses: salt and pepper (up to
  // ~20 %) would otherwise glue stray pixels to the contour and fray the band.
  thread_local cv::Mat bin;
  const cv::Mat roi = gray(blob.roi);
  const bool impulses = may_hold_impulses(roi);
  if (impulses) cv::medianBlur(roi, bin, 3);
  cv::threshold(impulses ? bin : roi, bin, blob.threshold, 255,
                blob.bright ? cv::THRESH_BINARY : cv::THRESH_BINARY_INV);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, blob.roi.tl());
  const cv::Point2f c(static_cast<float>(blob.center_px.x), static_cast<float>(blob.center_px.y));
  int best = -1;
  double best_area = 0;
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    const double area = cv::contourArea(contours[static_cast<std::size_t>(i)]);
    const bool encloses = cv::pointPolygonTest(contours[static_cast<std::size_t>(i)], c, false) >= 0;
    const double score = area + (encloses ? 1e12 : 0);
    if (score > best_area) {
      best_area = score;
      best = i;
    }
  }
  if (best < 0) return false;
  contour = std::move(contours[static_cast<std::size_t>(best)]);
  return true;
}

}  // namespace

std::vector<Blob> segment_tracked(const cv::Mat& gray, const SegmentParams& p, std::span<const Blob> prior) {
  std::vector<Blob> out;
  if (gray.empty() || gray.type() != CV_8UC1) return out;
  std::vector<cv::Point> contour;
  for (const Blob& old : prior) {
    Blob b = old;
    // Search a generous window: the sphere may have moved since the last frame.
    b.roi = padded_roi(old.center_px, old.radius_px, roi_pad(old.radius_px) + 0.25 * old.radius_px + 8, gray.size());
    if (b.roi.width < 8 || b.roi.height < 8) return {};
    if (!blob_contour(gray, b, contour)) return {};
    const cv::Moments m = cv::moments(contour);
    if (m.m00 <= 0) return {};
    const cv::Rect tight = cv::boundingRect(contour);
    b.center_px = {m.m10 / m.m00, m.m01 / m.m00};
    b.radius_px = 0.5 * std::max(tight.width, tight.height);
    const double fill = m.m00 / (M_PI * b.radius_px * b.radius_px);
    if (b.radius_px < p.min_radius_px || b.radius_px > p.max_radius_px) return {};
    // Lost, changed shape, or merged with something: let the cold search decide.
    if (std::abs(b.radius_px - old.radius_px) > 0.2 * old.radius_px + 2 || fill < p.min_fill) return {};
    b.touches_border = touches_border(tight, gray.size(), p.border_margin_px);
    b.roi = padded_roi(b.center_px, b.radius_px, roi_pad(b.radius_px), gray.size());
    estimate_levels(gray, b, p.level_fraction);
    b.contour = std::move(contour);  // blob_contour() refills it for the next blob
    out.push_back(std::move(b));
  }
  return out;
}

void boundary_band(const cv::Mat& gray, const Blob& blob, int half_width_px, std::vector<cv::Point>& out) {
  out.clear();
  std::vector<cv::Point> contour;
  if (blob.roi.empty() || !blob_contour(gray, blob, contour)) return;
  band_from_contour(contour, blob.roi, half_width_px, out);
}

void band_from_contour(std::span<const cv::Point> contour, const cv::Rect& roi, int half_width_px,
                       std::vector<cv::Point>& out) {
  out.clear();
  if (roi.empty() || contour.empty()) return;
  // Every pixel within h - 1/2 px of a contour pixel, each once, in raster
  // order. The contour runs along the inner boundary pixels, so this reaches
  // about h pixels either side of the threshold crossing (as a polyline of
  // width 2h - 1 would, at a fraction of the cost: a disc stamp per contour
  // pixel into a ROI mask, then one scan of the rows it touched).
  thread_local cv::Mat mask;
  mask.create(roi.size(), CV_8UC1);
  mask.setTo(0);
  const double rad = half_width_px - 0.5;
  const int ri = static_cast<int>(std::floor(rad));
  thread_local std::vector<cv::Point> disc;
  disc.clear();
  for (int dy = -ri; dy <= ri; ++dy)
    for (int dx = -ri; dx <= ri; ++dx)
      if (dx * dx + dy * dy <= rad * rad) disc.emplace_back(dx, dy);
  int x0 = mask.cols, x1 = -1, y0 = mask.rows, y1 = -1;
  std::uint8_t* base = mask.data;
  const auto step = static_cast<std::ptrdiff_t>(mask.step[0]);
  for (const cv::Point& q : contour) {
    const int cx = q.x - roi.x, cy = q.y - roi.y;
    x0 = std::min(x0, cx - ri);
    x1 = std::max(x1, cx + ri);
    y0 = std::min(y0, cy - ri);
    y1 = std::max(y1, cy + ri);
    if (cx >= ri && cy >= ri && cx + ri < mask.cols && cy + ri < mask.rows) {
      std::uint8_t* c = base + cy * step + cx;
      for (const cv::Point& d : disc) c[d.y * step + d.x] = 1;
      continue;
    }
    for (const cv::Point& d : disc) {
      const int x = cx + d.x, y = cy + d.y;
      if (x >= 0 && y >= 0 && x < mask.cols && y < mask.rows) base[y * step + x] = 1;
    }
  }
  x0 = std::max(x0, 0);
  x1 = std::min(x1, mask.cols - 1);
  y0 = std::max(y0, 0);
  y1 = std::min(y1, mask.rows - 1);
  out.reserve(contour.size() * static_cast<std::size_t>(2 * half_width_px + 1));
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* row = mask.ptr<std::uint8_t>(y);
    int x = x0;
    // Most of a row is empty: skip it 8 bytes at a time.
    for (; x + 8 <= x1 + 1; x += 8) {
      std::uint64_t word;
      std::memcpy(&word, row + x, sizeof word);
      if (!word) continue;
      for (int k = 0; k < 8; ++k)
        if (row[x + k]) out.emplace_back(x + k + roi.x, y + roi.y);
    }
    for (; x <= x1; ++x)
      if (row[x]) out.emplace_back(x + roi.x, y + roi.y);
  }
}

void thin_band(std::vector<cv::Point>& band, int max_candidates) {
  if (max_candidates <= 0 || static_cast<int>(band.size()) <= max_candidates) return;
  // Checkerboard keeps every normal sampled at 2 px steps in both axes; the
  // 2x2 lattice (1 in 4) for bands more than twice the limit.
  const bool quarter = static_cast<int>(band.size()) > 2 * max_candidates;
  std::erase_if(band, [quarter](const cv::Point& p) { return quarter ? ((p.x | p.y) & 1) != 0 : ((p.x + p.y) & 1) != 0; });
}

}  // namespace sphered
