// Real photographs of a ball in a hall (tests/data/real/spherecalib/, see its
// SOURCE): the shipped configs, the whole pipeline, cold frames. No ground
// truth: the ball is found in every frame, and the distances between its
// positions agree between the two viewpoints.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "app/config.hpp"
#include "measure/pipeline.hpp"
#include "support/frames.hpp"

using namespace sphered;

namespace {

using test_support::frame_of;

const std::string kReal = std::string(SPHERED_SOURCE_DIR) + "/tests/data/real/spherecalib/";
const int kScenes[] = {1, 2, 3, 5, 7};

struct RealResult {
  bool found = false;
  SphereResult s;
  int valid = 0;
};

// view: 'a' or 'b', the two camera positions (tests/data/real/spherecalib/SOURCE).
RealResult measure_real(char view, int scene) {
  const Config cfg = load_config(kReal + view + "_sphered.yaml");
  Pipeline pipe(cfg.calibration, cfg.pipeline);
  const cv::Mat img = cv::imread(kReal + view + "_s" + std::to_string(scene) + ".png", cv::IMREAD_GRAYSCALE);
  RealResult out;
  if (img.empty()) return out;
  const Measurement m = pipe.measure(frame_of(img));
  for (const SphereResult& s : m.spheres) {
    std::printf("  %c s%d: valid %d  ellipse (%.2f, %.2f) a %.2f b %.2f  z %.1f mm  rms %.3f  points %d  %s\n", view,
                scene, s.valid, s.ellipse.cx, s.ellipse.cy, s.ellipse.a, s.ellipse.b, s.position_mm[2], s.fit_rms_px,
                s.edge_points, s.reason.c_str());
    if (s.valid) {
      ++out.valid;
      out.found = true;
      out.s = s;
    }
  }
  return out;
}

}  // namespace

TEST(RealFrames, BallFoundInEveryFrameOfBothCameras) {
  for (char view : {'a', 'b'})
    for (int scene : kScenes) {
      const RealResult r = measure_real(view, scene);
      EXPECT_EQ(r.valid, 1) << "view " << view << " scene " << scene;
      if (!r.found) continue;
      // The ball is 150-250 px in image radius in these frames (visible).
      EXPECT_GT(r.s.ellipse.b, 150);
      EXPECT_LT(r.s.ellipse.a, 280);
    }
}

TEST(RealFrames, DistancesBetweenBallPositionsAgreeBetweenTheTwoCameras) {
  // Two cameras saw the same five ball positions. Where each camera stands
  // does not matter: the distance between two positions is the same in both
  // camera frames. No ground truth is needed, and the radius (not published
  // exactly) scales every distance of both cameras alike.
  std::vector<RealResult> r1, r2;
  for (int scene : kScenes) {
    r1.push_back(measure_real('a', scene));
    r2.push_back(measure_real('b', scene));
    ASSERT_TRUE(r1.back().found && r2.back().found) << "scene " << scene;
  }
  // Per-position uncertainty: the range dominates (l = R / sin(theta)): a
  // relative error e of the image size is e of the range. Noise: the size of a
  // fit to n edge points of RMS residual s is uncertain by ~ s / sqrt(n / 2).
  // But this ball's residuals are its shape (they vary smoothly along the rim,
  // 0.5-0.9 px RMS; it is an inflated exercise ball on a seat), which does not
  // average out over the points: counted as ~4 independent arcs, s / 2 more.
  const auto sigma = [](const SphereResult& s) {
    const double rho = 0.5 * (s.ellipse.a + s.ellipse.b);
    const double noise = s.fit_rms_px / std::sqrt(0.5 * std::max(1, s.edge_points));
    return cv::norm(s.position_mm) * std::hypot(noise, 0.5 * s.fit_rms_px) / rho;
  };
  double worst = 0, sum = 0;
  int pairs = 0;
  for (std::size_t i = 0; i < r1.size(); ++i)
    for (std::size_t j = i + 1; j < r1.size(); ++j) {
      const double d1 = cv::norm(r1[i].s.position_mm - r1[j].s.position_mm);
      const double d2 = cv::norm(r2[i].s.position_mm - r2[j].s.position_mm);
      // Each distance carries the uncertainty of both its ends.
      const double u = std::sqrt(std::pow(sigma(r1[i].s), 2) + std::pow(sigma(r1[j].s), 2) +
                                 std::pow(sigma(r2[i].s), 2) + std::pow(sigma(r2[j].s), 2));
      std::printf("  S%d-S%d: view A %.1f mm, view B %.1f mm, difference %.1f mm (%.2f %%), combined sd %.1f mm\n",
                  kScenes[i], kScenes[j], d1, d2, d1 - d2, 100 * (d1 - d2) / d2, u);
      EXPECT_LT(std::abs(d1 - d2), 3 * u) << "S" << kScenes[i] << "-S" << kScenes[j];
      worst = std::max(worst, std::abs(d1 - d2));
      sum += std::abs(d1 - d2);
      ++pairs;
    }
  std::printf("  inter-camera distance difference: mean %.1f mm, max %.1f mm over %d pairs\n", sum / pairs, worst,
              pairs);
}
