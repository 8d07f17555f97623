#pragma once
// Partial occlusion: a straight-edged object in front of a sphere replaces a
// sector of its rim by the object's own edge (a chord, inside the ellipse) and
// two junctions where the Zernike windows see both edges. The robust fit's
// MAD rejection cannot remove a third of the points, so that sector pulls the
// ellipse by tenths of a pixel. select_free_arc finds the sectors whose edge
// points disagree with the ellipse, drops them and their junctions, and refits
// on the free arc; the fit's covariance then grows by itself with the lost
// coverage. Pure; thread-safe with one scratch per thread.
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "measure/conic_fit.hpp"

namespace sphered {

struct ArcSelection {
  bool occluded = false;     // a sector of the rim was excluded and the ellipse refitted
  double free_fraction = 1;  // share of the rim (by angle about the centre) the fit uses
  int excluded_points = 0;
};

// pts: the undistorted edge points `fit` was made from (fit.inlier_mask
// indexes them); edge_width_px: the edge operator's blur width (the junction
// margin grows with it). On an occlusion, `fit` is replaced by the fit on the
// free arc (excluded points marked outliers). `masked` is scratch.
ArcSelection select_free_arc(std::span<const cv::Point2d> pts, EllipseFit& fit, const FitParams& params,
                             FitScratch& scratch, double edge_width_px, std::vector<cv::Point2d>& masked);

}  // namespace sphered
