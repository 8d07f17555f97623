#pragma once
// The measurement stages wired together:
//   segment -> boundary band -> Zernike edges -> undistort points ->
//   robust ellipse fit -> eccentricity correction / 3D centre -> ids, distances.
// Pipeline is stateful only in its tracking (ROIs from the previous frame);
// call measure() from one thread (the measurement thread). It owns the
// scratch buffers of every stage (BlobScratch): one Pipeline per measuring
// thread.
#include <cstdint>
#include <string>
#include <utility>
#include <limits>
#include <vector>

#include "sphered/camera_model.hpp"
#include "sphered/frame.hpp"
#include "measure/arc_select.hpp"
#include "measure/conic_fit.hpp"
#include "measure/profile_refine.hpp"
#include "measure/segment.hpp"
#include "measure/sphere.hpp"
#include "measure/zernike.hpp"
#include "targets/identify.hpp"
#include "sphered/measurement.hpp"

namespace sphered {

// How the edge operator meets a defocused (wide) edge; the edge width is
// estimated per sphere (zernike.hpp). windows: the Zernike window pair grows
// with the width (EdgeDetector levels); none: always 7x7 / 9x9 (the operator
// of the paper, which loses spheres above ~1.8 px of blur). Which method and
// why: docs/measurement.md.
enum class DefocusMethod { windows, none };

struct PipelineParams {
  double radius_mm = 14.0;                          // sphere.radius_mm
  SegmentParams segment;                            // segmentation.*
  zernike::EdgeParams edges;                        // edges.*
  FitParams fit;                                    // fit.*
  CenterMethod center_method = CenterMethod::cone;  // geometry.center_method
  int band_half_width_px = 3;                       // edges.band_half_width_px
  // edges.max_candidates: a band with more candidate pixels than this is thinned
  // on a lattice (every 2nd pixel as a checkerboard, or every 4th) before the
  // moments. The cost grows with the sphere's circumference while the centre's
  // precision stops improving long before (~1/sqrt(points) against the
  // systematic floor); 0 = never thin.
  int max_candidates = 2000;
  // edges.impulse_filter: before the moments, replace impulse-noise pixels
  // (saturated 0 / 255 values that differ from their 3x3 median by more than
  // edges.impulse_threshold grey levels) by the mean of their clean neighbours, inside the blob's ROI
  // only. Clean pixels are left bit-exact, so it costs no accuracy on clean
  // images; saturated sphere interiors are kept (their median is saturated too).
  bool impulse_filter = true;
  double impulse_threshold = 40;  // edges.impulse_threshold
  // edges.profile_refine: correct the fitted silhouette size from the pooled
  // radial profile (profile_refine.hpp); needed for shaded spheres.
  bool profile_refine = true;
  // edges.profile_reach_px: how far inside the silhouette a shaded sphere's
  // pixels enter the profile fit; 0 = automatic (0.4 x the image radius, within
  // [6, 24] px); either way at most 0.6 x the image radius (the limb model's end).
  // Outside, the fit reaches as far as the ROI has background, at most this far.
  double profile_reach_px = 0;
  bool tracking = true;         // segmentation.tracking: reuse previous ROIs
  double max_fit_rms_px = 0.5;  // fit.max_rms_px: plausibility
  int expected_spheres = 0;     // sphere.expected_count (0 = any)
  // sphere.max_shape_error_px: the fitted ellipse's semi-axes may differ from those a
  // sphere at the solved position would project by at most this much (rejects
  // non-spherical blobs: reflections, holes, two spheres merged).
  double max_shape_error_px = 0.5;
  DefocusMethod defocus = DefocusMethod::windows;  // see DefocusMethod
  int redetect_every = 25;  // segmentation.redetect_every: full search every N frames while tracking (0 = never)
  // sphere.expected_range_mm: [zmin, zmax] of the sphere centres' z (camera
  // frame); 0, 0 = not configured. With the calibration and radius_mm it bounds
  // the image radius of a candidate (SegmentParams::expected_*_radius_px, set
  // by the Pipeline) and a solved sphere outside it is reported invalid.
  double expected_zmin_mm = 0, expected_zmax_mm = 0;
  // targets: rigid targets; their spheres are identified by the geometry and
  // each gets a pose (targets/identify.hpp). Empty = ids by continuity only.
  std::vector<TargetSpec> targets;

  // ---- Uncertainty and partial occlusion (issue #11) ----
  // sphere.max_sigma_mm: a sphere whose 3D 1 sigma exceeds this is invalid.
  // Set it to the cell's tolerance; the default rejects images that hold too
  // little (a 10 px image at 3 m: sigma ~1-2 mm, and there the model's own
  // errors dominate - with a 5 mm gate they came out 8 mm off, |e|/sigma 2.9).
  double max_sigma_mm = 1.0;
  // A partially occluded sphere is measured from its free arc if at least
  // this share of its rim is free, else it is invalid.
  double min_free_rim = 0.6;
};

// The image radius range [min, max] (px) that a sphere of radius_mm with its
// centre at z in [zmin, zmax] can have anywhere in a frame of the camera's
// image size (or twice its principal point when none is set), with a margin
// for lens distortion. {0, 0} when zmax <= 0.
std::pair<double, double> expected_image_radius_px(const CameraModel& camera, double radius_mm, double zmin_mm,
                                                   double zmax_mm);

// Stages 2-4 for one blob: band -> edges -> undistort -> robust fit. Shared by
// Pipeline::measure and the evaluation code (plain-ellipse experiments).
struct BlobFit {
  bool ok = false;
  std::string reason;  // why !ok
  zernike::EdgeStats edges;
  EllipseFit fit;            // in undistorted pixels (after profile refinement)
  ProfileFit profile;        // the refinement's fit (ok = false when off or not applicable)
  int shaded = -1;           // the look decided or carried (Blob::shaded), -1 when refinement is off
  double shade_weight = -1;  // the look's weight decided or carried (Blob::shade_weight)
  ArcSelection arc;          // the free arc the fit used (partial occlusion)
  bool rim_gap = false;      // a gap without edge points the arc selection did not take for an occlusion
  // A clipped sphere (or backlit background) whose step extrapolates beyond
  // the 8-bit range: the level the unclipped step would reach (NaN when not
  // saturated). Beyond kClipHeadroom the size is an extrapolation: invalid.
  double clipped_level = std::numeric_limits<double>::quiet_NaN();
  bool clipped = false;           // the edge is clipped at 255 or 0 (pipeline.cpp, edge_clipped)
  bool clipped_unfitted = false;  // clipped, and the censored profile fit failed: invalid
  // clipped, and the censored profile leaves its look in doubt (a limb that
  // is significant but not conclusive): the flat and shaded sizes differ by
  // many sigmas there, and neither is known to be right: invalid.
  bool clipped_look_unclear = false;
  // A shaded partial rim (occluded, or an edge-search rim with an arc
  // missing): the growth its free arc's profile gives (undistorted px, the
  // ellipse already grown by it) and its 1 sigma; the tangent rays' edge
  // points grow by it too (pipeline.cpp, solve_blob). 0 otherwise.
  double arc_grow_px = 0, arc_grow_sd_px = 0;
  // Under ~2.7 half-widths of the operator's wider window (kMinRadiusPerHalfWindow
  // in pipeline.cpp) the Zernike size is biased: the size is then the profile
  // fit's alone, with this 1 sigma (px of uniform growth); 0 when it could not
  // be formed (the sphere is then rejected as too small). Also set for a
  // flat sphere whose edge width the operator could not estimate at the
  // level the profile's blur asks for (fit_blob): sized by the plain step.
  bool small_disc = false;
  double size_sd_px = 0;
};

// Every buffer the measurement of one blob reuses from call to call (no
// allocation in steady state): the scratch-buffer policy of zernike.hpp. The
// Pipeline owns one; any other caller of fit_blob owns its own, one per
// thread.
struct BlobScratch {
  cv::Mat roi_clean, roi_median, impulse;
  std::vector<cv::Point> band, band_full, band_local;
  std::vector<zernike::EdgePoint> edge_pts, edge_pts_alt;
  std::vector<cv::Point2d> dist_pts, undist_pts, inlier_pts, grown_pts;
  zernike::EdgeScratch edges;
  ProfileScratch profile;
  SegmentScratch segment;
  FitScratch fit;
  std::vector<cv::Point2d> arc_pts;
};

// widened: the second call of a blob whose profile asked for a wider edge
// window than the operator's own width estimate chose (at most one).
BlobFit fit_blob(const cv::Mat& gray, const Blob& blob, const CameraModel& camera, const UndistortTable& table,
                 const zernike::EdgeDetector& edges, const PipelineParams& params, BlobScratch& scratch,
                 bool widened = false);

class Pipeline {
 public:
  Pipeline(CameraModel camera, PipelineParams params);
  Measurement measure(const Frame& frame);  // never throws on bad data
  void reset_tracking() {
    prior_.clear();
    ids_.reset_tracking();
  }
  // Also return each fit's accepted edge points (SphereResult::edge_px). Off by
  // default: it costs a copy of a few thousand points per frame, which only a
  // reader that draws them (annotate/) wants.
  void set_collect_edges(bool on) { collect_edges_ = on; }
  const CameraModel& camera() const { return camera_; }
  const PipelineParams& params() const { return params_; }

 private:
  CameraModel camera_;
  PipelineParams params_;
  zernike::EdgeDetector edges_;
  UndistortTable table_;  // built for the first frame size seen
  cv::Size table_size_;
  // The stages of measure().
  std::string frame_error(const Frame& frame) const;  // empty when the frame can be measured
  struct FoundBlobs {
    std::vector<Blob> blobs;
    bool cold = false;        // a full search, not the tracked regions
    bool used_edges = false;  // the edge search found them (else the fast path)
  };
  FoundBlobs find_blobs(const cv::Mat& img);
  void carry_widths(std::vector<Blob>& found) const;
  void second_search(const cv::Mat& img, FoundBlobs& found, Measurement& m, std::vector<Blob>& tracked);
  // Measures one blob into m; returns the blob to track next frame when valid.
  bool measure_blob(const cv::Mat& img, Blob& blob, Measurement& m, std::vector<Blob>& tracked);

  std::vector<Blob> prior_;
  std::uint64_t frames_since_cold_ = 0;
  // segmentation.edge_search auto: the last cold search needed the edge search
  // (the Otsu fast path found no valid sphere), so the next one starts there.
  bool edges_first_ = false;
  BlobScratch scratch_;
  Identifier ids_;  // ids, targets, distances (the last stage)
  bool collect_edges_ = false;
};

}  // namespace sphered
