#pragma once
// Sub-pixel edge location with Zernike moments, evaluated only at candidate
// pixels (a thin band around a blob's boundary), on the grey image.
//
//  * classic: Ghosal & Mehrotra step model, one N x N window (default 7).
//  * improved (the paper): 7x7 masks at every candidate, 9x9 re-run on the 7x7
//    edge candidates; three distance estimates, all in pixels ((N/2) l, never
//    raw l): l1 = 7x7 Z20/Z'11, l2 = Gao's Z31 estimate sqrt((5 Z'31 + Z'11) /
//    (6 Z'11)) with the sign of l1, l3 = 9x9 Z20/Z'11; k = mean of the 7x7 and
//    9x9 step heights; accepted when k >= min_contrast, the spread of the three
//    <= max_spread_px and |offset| <= max_offset_px; placed with the 7x7
//    geometry. Additionally l1 and l3, and the 7x7 and 9x9 step heights, must
//    agree within a few times their median disagreement over the call (this is
//    what rejects salt/pepper and dust inside a window; see zernike.cpp). The position is (l1 + l3)/2: Gao's estimates are square roots
//    of small differences and much noisier (measured, see zernike.cpp), so l2
//    serves the consistency test only, and Gao's Z40 estimate is not used at
//    all: on pixel-sampled edges Z40 is dominated by the pixel staircase (it
//    returns ~0.5 px for every offset of an axis-aligned sharp edge and is
//    0.1 px off at sigma = 1 px).
//  * Edge width (blur): a blurred edge makes every moment ratio shrink toward
//    the window centre. With ramp_correction the ratios are inverted through a
//    blurred-step model (the step moments convolved with a Gaussian edge
//    profile across the edge, which is what a lens PSF or cv::GaussianBlur
//    produces), so the edge comes back at its geometric position. The width is
//    estimated per call from the data, pooled over the candidates: first the
//    width at which Gao's Z31 estimate agrees with the Z20 estimate (a strong
//    per-candidate signal), then refined to the width at which the Z20
//    estimates of the N and N+2 windows agree (they shrink the same offset
//    differently). The pixel's own area sampling acts on the moments like a
//    blur of ~1/6 px^2; it is part of the width used, and removed from the
//    reported blur_sigma_px. Classic with an estimated width also evaluates
//    the N+2 window (so its candidates need an (N+2)-wide margin).
//  * Curvature: on a curved edge the moments see the edge bent away from the
//    tangent line (first order: R = l - c(1 - l^2)/10 for a step, c the signed
//    curvature in unit-disk units) and blur moves the curved edge's level set
//    by s^2 c / 2. With curvature_correction the local curvature is taken from
//    the neighbouring edge normals of the same call and both effects are undone.
//
// Coordinates: image pixels, OpenCV convention (top-left pixel centre = (0,0),
// x right, y down). Normals point from dark to bright.
//
// Threading: EdgeDetector is immutable after construction (masks precomputed;
// the blurred-step model tables are built once per process behind a static
// initialiser) and detect() may be called from several threads at once, each
// with its own EdgeScratch.
//
// Scratch-buffer policy (the whole measurement layer): a per-frame function
// that reuses buffers takes them as an explicit scratch object owned by the
// caller - zernike::EdgeScratch here, ProfileScratch (profile_refine.hpp),
// SegmentScratch (segment.hpp) - never as hidden thread_local or static
// state. The Pipeline owns one BlobScratch holding all of them (pipeline.hpp);
// one Pipeline per measuring thread, so no scratch is ever shared between
// threads and steady-state frames do not allocate. The overloads without a
// scratch make a temporary one: for tests, tools and one-off calls.
#include <array>
#include <complex>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "sphered/enum_names.hpp"

namespace sphered::zernike {

// Area sampling of the image and area-integrated masks together act on Z20 like
// a blur of ~1/6 px^2 (two unit boxes): EdgeStats::width_var_r holds it, the
// reported blur (EdgeStats::blur_sigma_px) excludes it.
inline constexpr double kPixelVariance = 1.0 / 6.0;

enum class Operator { classic, improved };
// edges.operator
inline constexpr EnumTable<Operator, 2> kOperatorNames{
    {{Operator::improved, "improved"}, {Operator::classic, "classic"}}};
const char* to_string(Operator op);

// Area-integrated masks of the conjugate Zernike polynomials over an N x N
// window with the unit disk inscribed (see docs/method.md section 5). Correlation
// convention (like cv::filter2D). No (n+1)/pi normalisation.
// N must be odd and in [3, 31]; throws std::invalid_argument otherwise (a
// start-up error: masks are built when the detector is configured).
struct MaskSet {
  int N = 0;
  cv::Mat M00, M11re, M11im, M20, M31re, M31im, M40;  // CV_64F, N x N
};
MaskSet make_masks(int N);

// Raw moments at one pixel (window centred on it), double precision.
// `gray` may be CV_8UC1, CV_16UC1, CV_32FC1 or CV_64FC1. Returns all zeros
// when the window does not fit inside the image or the type is unsupported.
struct Moments {
  double Z00 = 0;
  std::complex<double> Z11, Z31;
  double Z20 = 0, Z40 = 0;
};
Moments moments_at(const cv::Mat& gray, const MaskSet& masks, cv::Point p);

// Which moment loop this process runs: "avx2+fma" or "portable" (logged at
// start-up; SPHERED_DISABLE_AVX2=1 in the environment forces "portable").
const char* moment_loop();

struct EdgeParams {
  Operator op = Operator::improved;  // edges.operator: classic | improved
  int window = 7;                    // edges.window (classic only; improved is 7 + 9)
  double min_contrast = 8.0;         // edges.min_contrast: step height k, grey levels
  double max_spread_px = 0.25;       // edges.max_spread_px: agreement of l1, l2, l3
  double max_offset_px = 0.75;       // edges.max_offset_px: |edge - pixel centre|
  bool ramp_correction = true;       // edges.ramp_correction: undo blur shrinkage
  // edges.edge_width_px: < 0 = estimate from data. Otherwise the edge width as the
  // half-width of the equivalent linear ramp (same second moment as the edge
  // profile's derivative: w_px = sqrt(3) * sigma for a Gaussian blur).
  double edge_width_px = -1;
  bool curvature_correction = true;  // edges.curvature_correction: undo the curved-edge bias
};

struct EdgePoint {
  double x = 0, y = 0;    // sub-pixel edge position, pixels (distorted image)
  double nx = 0, ny = 0;  // unit normal, from dark to bright
  double contrast = 0;    // step height k, grey levels
  double offset_px = 0;   // signed distance from the pixel centre along the normal
  double spread_px = 0;   // spread of the distance estimates (improved only)
  double curvature = 0;   // signed local curvature used, 1/px (> 0: bright side convex)
};

struct EdgeStats {
  int candidates = 0, accepted = 0;
  int skipped_border = 0;     // candidates whose window left the image
  int rejected_contrast = 0;  // k < min_contrast
  int rejected_offset = 0;    // |offset| > max_offset_px
  int rejected_spread = 0;    // estimates or windows disagree (improved only)
  // Improved only: the adaptive limits of the 7x7 / 9x9 agreement tests used
  // in this call (|l1 - l3| in px, |k1 - k2| / (k1 + k2)).
  double agreement_limit_px = 0;
  double contrast_agreement_limit = 0;
  double edge_width_px = 0;      // width used for the ramp correction (ramp half-width, px)
  double blur_sigma_px = 0;      // the same width as a Gaussian sigma (edge_width_px / sqrt(3))
  bool width_estimated = false;  // true when edge_width_px came from this call's data
  int width_samples = 0;         // candidates that entered the width estimate
  // The estimate's two widths (sigma^2, px^2: for the Z20 and the Z31 estimates);
  // pass them back as a WidthSeed for the same object in the next frame.
  double width_var_r = 0, width_var_q = 0;
  int window_px = 0;  // main window used (improved: 7, or a defocus level's wider pair)
};

// detect()'s reusable buffers (see the policy above). Opaque. Copying gives a
// fresh, empty scratch: its content is never state, only capacity.
class EdgeScratch {
 public:
  EdgeScratch();
  ~EdgeScratch();
  EdgeScratch(const EdgeScratch&);
  EdgeScratch& operator=(const EdgeScratch&);
  EdgeScratch(EdgeScratch&&) noexcept;
  EdgeScratch& operator=(EdgeScratch&&) noexcept;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  friend class EdgeDetector;
};

class EdgeDetector {
 public:
  // Throws std::invalid_argument on an even / out-of-range window (start-up).
  explicit EdgeDetector(EdgeParams params = {});
  const EdgeParams& params() const { return params_; }
  // candidates: pixel coordinates in `gray` (CV_8UC1; CV_16UC1 and CV_32FC1 are
  // accepted too). Windows that do not fit inside the image are skipped.
  // Appends accepted points to `out`. All candidates of one call should belong
  // to one object (one blob's band): the edge width and the curvature are
  // estimated from them jointly. Never throws on image content.
  EdgeStats detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out) const;
  // Same, with the previous frame's width of this object as the starting point
  // of the width estimate: it is still estimated from this call's data, but one
  // refinement step per stage replaces the search from scratch.
  struct WidthSeed {
    double var_r = 0, var_q = 0;  // EdgeStats::width_var_r / width_var_q
  };
  EdgeStats detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out,
                   const WidthSeed* seed) const;
  // The same with the caller's scratch (no allocation once it has grown).
  EdgeStats detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out,
                   const WidthSeed* seed, EdgeScratch& scratch) const;

  // Defocus (improved operator): the window pair grows with the edge width.
  // The blurred-step model holds for any window, but the moments' sensitivity
  // to the offset falls as the edge fills the window (s = sigma / (N/2) in
  // unit-disk units): past s ~ 0.5 the 7x7 / 9x9 estimates are so noisy and
  // the Z31 estimate so flat that the consistency tests reject nearly every
  // candidate (blur 2 px: 9-25 of ~500 survive), and past s = 0.8 the model
  // table ends. Level L runs the pair (N, N + 2), N = 7 + 4 L, chosen as the
  // smallest with sqrt(var_r) <= kMaxWidthPerHalfWindow * N / 2. Measured
  // against two alternatives (docs/measurement.md): this is the most accurate.
  static constexpr int kWindowLevels = 4;                  // N = 7, 11, 15, 19
  static constexpr double kMaxWidthPerHalfWindow = 0.48;   // s at which a level hands over
  static constexpr double kModelWidthPerHalfWindow = 0.8;  // s where the model table ends
  static constexpr int window_of_level(int level) { return 7 + 4 * level; }
  static constexpr int level_of_window(int window_px) { return (window_px - 7) / 4; }  // EdgeStats::window_px
  // The level whose window suits an edge of effective width var_r (px^2,
  // EdgeStats::width_var_r); 0 for the classic operator.
  int level_for_width(double var_r) const;
  // True when the estimate of this call sits at the widest width the level's
  // model covers (the edge may be wider still: try the next level).
  static bool width_at_limit(const EdgeStats& st, int level);
  EdgeStats detect(const cv::Mat& gray, std::span<const cv::Point> candidates, std::vector<EdgePoint>& out,
                   const WidthSeed* seed, EdgeScratch& scratch, int level) const;

 private:
  EdgeParams params_;
  MaskSet m7_, m9_;
  // Packed single-precision masks for the hot loop: per window pixel 8 floats
  // (Z00, Re Z11, Im Z11, Z20, Re Z31, Im Z31, Z40, 0).
  std::vector<float> packed_classic_, packed_partner_, packed7_, packed9_;
  std::array<std::pair<std::vector<float>, std::vector<float>>, kWindowLevels> level_masks_;  // (N, N + 2) per level
  int classic_n_ = 7;
};

}  // namespace sphered::zernike
