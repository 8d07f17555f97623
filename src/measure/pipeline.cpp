#include "sphered/measure/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace sphered {

Pipeline::Pipeline(CameraModel camera, PipelineParams params)
    : camera_(std::move(camera)), params_(std::move(params)), edges_(params_.edges) {}

namespace {

std::string size_text(cv::Size s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

// The ellipse a sphere at X would project to, compared with the fitted one:
// a blob that is not a sphere (reflection, two spheres merged, a hole) gives an
// ellipse whose aspect ratio no sphere at that position could have.
double shape_error_px(const Ellipse& fitted, const cv::Vec3d& X, double radius_mm, const CameraModel& cam) {
  const auto predicted = sphere_image_conic(X, radius_mm, cam).ellipse();
  if (!predicted) return std::numeric_limits<double>::infinity();
  return std::max(std::abs(predicted->a - fitted.a), std::abs(predicted->b - fitted.b));
}

}  // namespace

Measurement Pipeline::measure(const Frame& frame) {
  const auto t0 = std::chrono::steady_clock::now();
  Measurement m;
  m.frame = frame.meta;
  const auto finish = [&]() -> Measurement {
    m.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return std::move(m);
  };

  if (frame.meta.status != FrameStatus::ok) {
    m.status = MeasureStatus::error;
    m.error = frame.meta.error.empty() ? std::string("frame ") + to_string(frame.meta.status) : frame.meta.error;
    return finish();
  }
  const cv::Mat& img = frame.image;
  if (img.empty() || img.type() != CV_8UC1) {
    m.status = MeasureStatus::error;
    m.error = "frame is empty or not 8-bit mono";
    prior_.clear();
    return finish();
  }
  if (camera_.image_size && img.size() != *camera_.image_size) {
    m.status = MeasureStatus::error;
    m.error = "wrong frame size " + size_text(img.size()) + ", calibration is for " + size_text(*camera_.image_size);
    prior_.clear();
    return finish();
  }

  std::vector<Blob> blobs;
  const bool redetect = params_.redetect_every > 0 && frames_since_cold_ >= static_cast<std::uint64_t>(params_.redetect_every);
  if (params_.tracking && !prior_.empty() && !redetect) blobs = segment_tracked(img, params_.segment, prior_);
  if (blobs.empty()) {
    blobs = segment_frame(img, params_.segment);
    frames_since_cold_ = 0;
  } else {
    ++frames_since_cold_;
  }

  std::vector<Blob> tracked;
  for (const Blob& blob : blobs) {
    SphereResult r;
    r.roi = blob.roi;
    r.ellipse = {blob.center_px.x, blob.center_px.y, blob.radius_px, blob.radius_px, 0};
    r.ellipse_center_px = r.center_px = blob.center_px;
    const auto reject = [&](std::string why) {
      r.valid = false;
      r.reason = std::move(why);
      m.spheres.push_back(r);
    };
    if (blob.touches_border) {
      reject("cut by the image border");
      continue;
    }
    boundary_band(img, blob, params_.band_half_width_px, band_);
    edge_pts_.clear();
    const zernike::EdgeStats st = edges_.detect(img, band_, edge_pts_);
    r.edge_width_px = st.edge_width_px;
    r.edge_points = st.accepted;
    if (static_cast<int>(edge_pts_.size()) < params_.fit.min_points) {
      reject("too few edge points (" + std::to_string(edge_pts_.size()) + " < fit.min_points " +
             std::to_string(params_.fit.min_points) + ")");
      continue;
    }
    dist_pts_.resize(edge_pts_.size());
    for (std::size_t i = 0; i < edge_pts_.size(); ++i) dist_pts_[i] = {edge_pts_[i].x, edge_pts_[i].y};
    camera_.undistort_pixels(dist_pts_, undist_pts_);

    const EllipseFit fit = fit_ellipse_robust(undist_pts_, params_.fit);
    if (!fit.ok) {
      reject("ellipse fit failed: " + fit.reason);
      continue;
    }
    r.ellipse = fit.ellipse;
    r.conic = fit.conic;
    r.ellipse_center_px = r.center_px = {fit.ellipse.cx, fit.ellipse.cy};
    r.edge_points = fit.inliers;
    r.fit_rms_px = fit.rms_px;
    if (fit.rms_px > params_.max_fit_rms_px) {
      reject("fit residual " + std::to_string(fit.rms_px) + " px > fit.max_rms_px");
      continue;
    }
    // The tangent-ray method uses the inlier edge points only.
    inlier_pts_.clear();
    if (params_.center_method == CenterMethod::tangent)
      for (std::size_t i = 0; i < undist_pts_.size(); ++i)
        if (fit.inlier_mask[i]) inlier_pts_.push_back(undist_pts_[i]);
    const SphereSolution sol =
        solve_sphere(params_.center_method, fit.conic, inlier_pts_, camera_, params_.radius_mm);
    if (!sol.ok) {
      reject("sphere solution failed: " + sol.reason);
      continue;
    }
    r.center_px = sol.center_px;
    r.position_mm = sol.position_mm;
    const double shape = shape_error_px(fit.ellipse, sol.position_mm, params_.radius_mm, camera_);
    if (!(shape <= params_.max_shape_error_px)) {
      reject("not sphere-shaped: axes differ by " + std::to_string(shape) + " px from a sphere at that position");
      continue;
    }
    r.valid = true;
    m.spheres.push_back(r);

    // Track from the distorted edge points' extent: exact even near the corners.
    Blob next = blob;
    const cv::Rect ext = cv::boundingRect(band_);
    next.center_px = {ext.x + 0.5 * (ext.width - 1), ext.y + 0.5 * (ext.height - 1)};
    next.radius_px = 0.5 * std::max(ext.width, ext.height) - params_.band_half_width_px;
    tracked.push_back(next);
  }
  // Tracking is only trusted while every blob of the frame was measured.
  if (tracked.size() == blobs.size()) prior_ = std::move(tracked);
  else prior_.clear();

  std::sort(m.spheres.begin(), m.spheres.end(),
            [](const SphereResult& a, const SphereResult& b) { return a.center_px.x < b.center_px.x; });
  for (std::size_t i = 0; i < m.spheres.size(); ++i) m.spheres[i].id = static_cast<int>(i);
  for (std::size_t i = 0; i < m.spheres.size(); ++i) {
    if (!m.spheres[i].valid) continue;
    for (std::size_t j = i + 1; j < m.spheres.size(); ++j) {
      if (!m.spheres[j].valid) continue;
      m.distances.push_back({static_cast<int>(i), static_cast<int>(j),
                             sphere_distance_mm(m.spheres[i].position_mm, m.spheres[j].position_mm)});
    }
  }
  m.status = m.spheres.empty() ? MeasureStatus::no_sphere : MeasureStatus::ok;
  return finish();
}

}  // namespace sphered
