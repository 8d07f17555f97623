#pragma once
// Stage 1: find each sphere's blob cheaply. Cold search works on a decimated
// view of the frame (never per-pixel work on all 5 MP); steady-state search
// only looks inside the previous frame's regions. Pure; thread-safe (each
// thread with its own SegmentScratch: the scratch-buffer policy of zernike.hpp).
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/enum_names.hpp"

namespace sphered {

enum class Polarity { automatic, bright, dark };
// segmentation.polarity
inline constexpr EnumTable<Polarity, 3> kPolarityNames{
    {{Polarity::automatic, "auto"}, {Polarity::bright, "bright"}, {Polarity::dark, "dark"}}};
const char* to_string(Polarity p);

// segmentation.edge_search: when the cold search looks for round silhouette
// edges (segment_edges) instead of, or after, the global Otsu threshold.
//   automatic: Otsu first (uniform backgrounds: backlight, dark matte cell);
//              edges when that finds no valid sphere (or fewer than
//              sphere.expected_count), and from then on edges first until a
//              cold search finds nothing with them;
//   off:       Otsu only (today's behaviour);
//   always:    edges only.
enum class EdgeSearch { automatic, off, always };
const char* to_string(EdgeSearch e);

struct SegmentParams {
  Polarity polarity = Polarity::automatic;  // segmentation.polarity: auto | bright | dark
  int decimation = 4;                       // segmentation.decimation (1..16)
  double threshold = -1;                    // segmentation.threshold: grey level for the coarse search, < 0 = Otsu
  // segmentation.level_fraction: the band is centred on the crossing of
  // background + f * (sphere - background), measured locally per blob. Below 0.5
  // so that shaded spheres (whose level drops toward the limb) keep their
  // silhouette inside the band.
  double level_fraction = 0.3;
  double min_radius_px = 8;     // segmentation.min_radius_px
  double max_radius_px = 1200;  // segmentation.max_radius_px
  double min_fill = 0.6;        // segmentation.min_fill: blob area / enclosing-circle area
  int max_blobs = 16;           // segmentation.max_blobs
  int border_margin_px = 6;     // segmentation.border_margin_px

  // --- where and how large (segmentation.search_roi, sphere.expected_range_mm) ---
  // segmentation.search_roi: only candidates whose centre lies in one of these
  // rectangles (full-resolution pixels) or in the mask's non-zero pixels are
  // kept; both empty = the whole frame. The mask, when given, has the frame's size.
  std::vector<cv::Rect> search_rects;
  cv::Mat search_mask;  // CV_8UC1
  // The image radius a sphere of sphere.radius_mm can have anywhere in the
  // frame within sphere.expected_range_mm (Pipeline derives it from the
  // calibration); 0 = not configured. Candidates outside are reported, with
  // that reason, and never measured.
  double expected_min_radius_px = 0, expected_max_radius_px = 0;

  // --- the edge-based cold search (segment_edges) ---
  EdgeSearch edge_search = EdgeSearch::automatic;  // segmentation.edge_search
  // segmentation.min_rim_fraction: the fraction of the circumference that must
  // show a sphere edge (contrast >= edge_min_contrast, the sphere's polarity,
  // on the fitted rim); less and the candidate is reported "too little usable rim".
  double min_rim_fraction = 0.5;
  double edge_min_contrast = 8;  // edges.min_contrast (grey levels across the rim)
};

struct Blob {
  cv::Rect roi;                        // full-resolution region containing the blob and a margin
  cv::Point2d center_px;               // rough centre (distorted image)
  double radius_px = 0;                // rough radius
  bool bright = true;                  // bright-on-dark
  double level_in = 0, level_out = 0;  // grey levels inside / outside
  double threshold = 0;                // grey level between them
  bool touches_border = false;         // cut by the image border: reported invalid, not measured
  // Whether the profile refinement found the sphere shaded (limb darkening):
  // -1 not decided yet, 0 flat, 1 shaded. Decided by the full search and
  // carried while the blob is tracked (the look of a sphere does not change
  // from one frame to the next; the periodic full search decides again), which
  // also keeps the decision from flipping on noise between frames.
  int shaded = -1;
  // The same decision as the share of the profile's correction applied
  // (ProfileFit::weight, 0..1; -1 not decided): carried with `shaded`.
  double shade_weight = -1;
  // The edge width estimated on the previous frame (EdgeStats::width_var_r / _q,
  // px^2), < 0 when none: the next frame's estimate starts from it.
  double width_var_r = -1, width_var_q = -1;
  // The edge width (px^2, as width_var_r) the wide profile fit measured the
  // last time it ran on this blob (a flat sphere's tracked frames skip it),
  // < 0 when none: a frame whose own estimate collapses far below it is
  // measured again (Pipeline, fit_blob).
  double profile_var = -1;
  // The contour segment_tracked traced (at the previous frame's threshold, full-image
  // coordinates): the band is built from it instead of tracing the blob again.
  // Empty after the cold search.
  std::vector<cv::Point> contour;

  // Set by the edge search (segment_edges / segment_tracked on an edge blob):
  // contour then holds only the rim arcs that have a sphere edge, so the band
  // never reaches the support, the sphere's own shadow or a same-grey
  // background. rim_fraction is the share of the circumference they cover.
  bool from_edges = false;
  double rim_fraction = 1;
  // Non-empty: the candidate is not a measurable sphere (outside the expected
  // image radius, too little usable rim); reported valid: false with this reason.
  std::string reason;
};

// Reusable buffers of the contour tracing and band stamping (caller-owned).
struct SegmentScratch {
  cv::Mat bin, mask;
  std::vector<cv::Point> disc, contour;
};

// Cold: whole frame (decimated).
std::vector<Blob> segment_frame(const cv::Mat& gray, const SegmentParams& params);
// Cold, from edges instead of a global threshold: circle evidence from the
// gradient (cv::HoughCircles, HOUGH_GRADIENT_ALT) on a decimated frame, each
// circle then re-found at full resolution along radial rays (the strongest
// step of the sphere's polarity near the circle), a RANSAC circle through
// those rim points and an ellipse through its inliers. The blob's contour is
// the ellipse over the arcs that have a rim edge only. Pure; thread-safe.
std::vector<Blob> segment_edges(const cv::Mat& gray, const SegmentParams& params);
// The full-resolution rim search of segment_edges around a known circle
// (centre, radius, +-search_px along each ray): fills blob (from_edges, contour,
// levels, roi, rim_fraction, reason). False when no rim was found at all.
// from_prior: centre and radius are last frame's fit of this rim (tracking):
// no RANSAC, least squares from there.
bool refine_rim(const cv::Mat& gray, const SegmentParams& params, cv::Point2d center, double radius, double search_px,
                Blob& blob, bool from_prior = false);
// Whether a full-resolution point is inside segmentation.search_roi.
bool in_search_region(const SegmentParams& params, cv::Point2d p);
// Steady state: re-find blobs inside (enlarged) prior ROIs. Returns an empty
// vector if any prior blob is lost, so the caller falls back to segment_frame.
std::vector<Blob> segment_tracked(const cv::Mat& gray, const SegmentParams& params, std::span<const Blob> prior);
std::vector<Blob> segment_tracked(const cv::Mat& gray, const SegmentParams& params, std::span<const Blob> prior,
                                  SegmentScratch& scratch);
// Impulse (salt-and-pepper) noise is saturated pixels: a region without any 0
// or 255 holds none, and the impulse-specific work on it (median, filter) is
// skipped - the usual case for a well-exposed camera.
bool may_hold_impulses(const cv::Mat& gray_region);

// Candidate pixels for the edge operator: pixels within half_width of the
// blob's boundary (threshold crossing), found on the grey image in blob.roi.
void boundary_band(const cv::Mat& gray, const Blob& blob, int half_width_px, std::vector<cv::Point>& out);
void boundary_band(const cv::Mat& gray, const Blob& blob, int half_width_px, std::vector<cv::Point>& out,
                   SegmentScratch& scratch);
// The band around an already traced contour (full-image coordinates), clipped
// to roi: every pixel within half_width - 1/2 of a contour pixel, once, in
// raster order.
void band_from_contour(std::span<const cv::Point> contour, const cv::Rect& roi, int half_width_px,
                       std::vector<cv::Point>& out);
void band_from_contour(std::span<const cv::Point> contour, const cv::Rect& roi, int half_width_px,
                       std::vector<cv::Point>& out, SegmentScratch& scratch);
// Thins a band with more than max_candidates pixels on a lattice (every 2nd
// pixel as a checkerboard, every 4th when more than twice the limit); the
// order of the kept pixels is unchanged. max_candidates <= 0: no thinning.
void thin_band(std::vector<cv::Point>& band, int max_candidates);

}  // namespace sphered
