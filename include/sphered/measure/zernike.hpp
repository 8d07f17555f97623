#pragma once
// Sub-pixel edge location with Zernike moments, evaluated only at candidate
// pixels (a thin band around a blob's boundary), on the grey image.
//
//  * classic: Ghosal & Mehrotra step model, one N x N window (default 7).
//  * improved (the paper): 7x7 masks at every candidate, 9x9 re-run on the 7x7
//    edge candidates; three distance estimates (l1, l2 from Gao's ramp model,
//    l3 from 9x9) averaged in pixels, contrast and consistency thresholds,
//    point placed with the 7x7 geometry.
//  * Edge width (blur) is handled with the ramp model so a blurred edge is not
//    pulled toward the pixel centre; the width is estimated from the data.
//
// EdgeDetector is immutable after construction (masks precomputed) and may be
// used from several threads at once.
#include <complex>
#include <span>
#include <vector>

#include <opencv2/core.hpp>

namespace sphered::zernike {

enum class Operator { classic, improved };
const char* to_string(Operator op);

// Area-integrated masks of the conjugate Zernike polynomials over an N x N
// window with the unit disk inscribed (see NOTES.md section 5). Correlation
// convention (like cv::filter2D). No (n+1)/pi normalisation.
struct MaskSet {
  int N = 0;
  cv::Mat M00, M11re, M11im, M20, M31re, M31im, M40;  // CV_64F, N x N
};
MaskSet make_masks(int N);

// Raw moments at one pixel (window centred on it).
struct Moments {
  double Z00 = 0;
  std::complex<double> Z11, Z31;
  double Z20 = 0, Z40 = 0;
};
Moments moments_at(const cv::Mat& gray, const MaskSet& masks, cv::Point p);

struct EdgeParams {
  Operator op = Operator::improved;  // edges.operator: classic | improved
  int window = 7;                    // edges.window (classic only; improved is 7 + 9)
  double min_contrast = 8.0;         // edges.min_contrast: step height k, grey levels
  double max_spread_px = 0.25;       // edges.max_spread_px: agreement of l1, l2, l3
  double max_offset_px = 0.75;       // edges.max_offset_px: |edge - pixel centre|
  bool ramp_correction = true;       // edges.ramp_correction: undo blur shrinkage
  double edge_width_px = -1;         // edges.edge_width_px: < 0 = estimate from data
};

struct EdgePoint {
  double x = 0, y = 0;       // sub-pixel edge position, pixels (distorted image)
  double nx = 0, ny = 0;     // unit normal, from dark to bright
  double contrast = 0;       // step height k, grey levels
  double offset_px = 0;      // signed distance from the pixel centre along the normal
  double spread_px = 0;      // spread of the distance estimates (improved only)
};

struct EdgeStats {
  int candidates = 0, accepted = 0;
  double edge_width_px = 0;  // width used for the ramp correction
};

class EdgeDetector {
 public:
  explicit EdgeDetector(EdgeParams params = {});
  const EdgeParams& params() const { return params_; }
  // candidates: pixel coordinates in `gray` (CV_8UC1). Windows that do not fit
  // inside the image are skipped. Appends accepted points to `out`.
  EdgeStats detect(const cv::Mat& gray, std::span<const cv::Point> candidates,
                   std::vector<EdgePoint>& out) const;

 private:
  EdgeParams params_;
  MaskSet m7_, m9_;
};

}  // namespace sphered::zernike
