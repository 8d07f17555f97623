// Accuracy targets of the measurement core, asserted on the project's own
// simulator with fixed seeds (the figures tools/accuracy-report prints).
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

#include "eval/experiments.hpp"
#include "measure/zernike.hpp"

using namespace sphered;
using namespace sphered::eval;

namespace {

void expect_axis(const AxisStats& s, double mean_bound, double max_bound, const char* what) {
  EXPECT_EQ(s.failed, 0) << what;
  EXPECT_GT(s.n, 40) << what;
  EXPECT_LE(s.mean_x, mean_bound) << what;
  EXPECT_LE(s.mean_y, mean_bound) << what;
  EXPECT_LE(s.max_x, max_bound) << what;
  EXPECT_LE(s.max_y, max_bound) << what;
  std::printf("%-40s mean %.4f / %.4f  max %.4f / %.4f px (n=%d)\n", what, s.mean_x, s.mean_y, s.max_x, s.max_y, s.n);
}

}  // namespace

TEST(Accuracy, EllipseCentreProtocolImprovedZernike) {
  expect_axis(ellipse_centre_protocol(paper_ellipse_protocol(140, 11), EdgeMethod::improved_zernike), 0.005, 0.02,
              "140x140 improved");
  expect_axis(ellipse_centre_protocol(paper_ellipse_protocol(280, 12), EdgeMethod::improved_zernike), 0.005, 0.02,
              "280x280 improved");
}

TEST(Accuracy, EllipseCentreProtocolSaltAndPepper) {
  for (int size : {140, 280}) {
    EllipseProtocol p = paper_ellipse_protocol(size, 13 + static_cast<std::uint64_t>(size));
    p.salt_pepper = {0.0, 0.05, 0.10, 0.15, 0.20};
    p.offsets_per_angle = 1;
    expect_axis(ellipse_centre_protocol(p, EdgeMethod::improved_zernike), 0.01, 0.04,
                size == 140 ? "140x140 improved, s&p 0-0.2" : "280x280 improved, s&p 0-0.2");
  }
}

TEST(Accuracy, ImprovedBeatsClassicAndPixelContours) {
  const auto improved = ellipse_centre_protocol(paper_ellipse_protocol(140, 21), EdgeMethod::improved_zernike);
  const auto classic = ellipse_centre_protocol(paper_ellipse_protocol(140, 21), EdgeMethod::classic_zernike);
  const auto contour = ellipse_centre_protocol(paper_ellipse_protocol(140, 21), EdgeMethod::pixel_contour);
  EXPECT_LT(improved.mean_x + improved.mean_y, classic.mean_x + classic.mean_y);
  EXPECT_LT(improved.mean_x + improved.mean_y, contour.mean_x + contour.mean_y);
}

TEST(Accuracy, DistanceExperimentTenMillimetreSteps) {
  for (const auto& group :
       {stage_positions({-25, 44, 300}, {1, 0, 0}, 10, 6), stage_positions({40, -25, 295}, {0, 1, 0}, 10, 6)}) {
    const StepStats s =
        distance_experiment(paper_step_experiment(group, 31), EdgeMethod::improved_zernike, CenterMethod::cone);
    ASSERT_EQ(s.failed, 0);
    ASSERT_EQ(s.step_error_mm.size(), 5u);
    EXPECT_LE(s.mean_abs_step, 0.002);
    EXPECT_LE(s.max_abs_step, 0.005);
    EXPECT_LE(s.max_position, 0.05);
    std::printf("10 mm steps: mean %.5f max %.5f mm, 3D max %.4f mm\n", s.mean_abs_step, s.max_abs_step,
                s.max_position);
  }
}

TEST(Accuracy, DistanceExperimentFiveMillimetreSteps) {
  const StepStats s = distance_experiment(paper_step_experiment(stage_positions({-25, -30, 305}, {1, 0, 0}, 5, 11), 41),
                                          EdgeMethod::improved_zernike, CenterMethod::cone);
  ASSERT_EQ(s.failed, 0);
  ASSERT_EQ(s.step_error_mm.size(), 10u);
  EXPECT_LE(s.mean_abs_step, 0.002);
  EXPECT_LE(s.max_abs_step, 0.005);
  EXPECT_LE(s.max_position, 0.05);
  std::printf("5 mm steps: sum %.5f mean %.5f max %.5f mm\n", s.sum_abs_step, s.mean_abs_step, s.max_abs_step);
}

TEST(Accuracy, PositionNearImageCornersAndCorrectionMatters) {
  const StepExperiment e = paper_step_experiment(corner_positions(sim::paper_camera(), 300), 51);
  const StepStats corrected = distance_experiment(e, EdgeMethod::improved_zernike, CenterMethod::cone);
  const StepStats uncorrected = distance_experiment(e, EdgeMethod::improved_zernike, CenterMethod::ellipse_centre);
  ASSERT_EQ(corrected.failed, 0);
  ASSERT_EQ(uncorrected.failed, 0);
  EXPECT_LE(corrected.max_position, 0.05);
  // Several pixels of eccentricity at the corners: without the correction the
  // 3D error is an order of magnitude larger.
  EXPECT_GT(uncorrected.mean_position, 5 * corrected.mean_position);
  EXPECT_GT(uncorrected.max_position, 0.2);
  std::printf("corners: corrected max %.4f mm, uncorrected max %.4f mm\n", corrected.max_position,
              uncorrected.max_position);
}

TEST(Accuracy, CorrectionReducesStepErrorOffAxis) {
  const StepExperiment e = paper_step_experiment(stage_positions({-25, 44, 300}, {1, 0, 0}, 10, 6), 61);
  const StepStats corrected = distance_experiment(e, EdgeMethod::improved_zernike, CenterMethod::cone);
  const StepStats uncorrected = distance_experiment(e, EdgeMethod::improved_zernike, CenterMethod::ellipse_centre);
  EXPECT_GT(uncorrected.mean_abs_step, 3 * corrected.mean_abs_step);
}

namespace {
MultiSphereStats three_spheres(sim::Look look, double z) {
  const MultiSphereStats st =
      multi_sphere_experiment(three_sphere_scene(look, z), EdgeMethod::improved_zernike, CenterMethod::cone);
  std::printf("%s z=%.0f: distance error max %.4f mm, 3D max %.4f mm\n", sim::to_string(look), z,
              st.max_distance_error_mm, st.max_position_error_mm);
  return st;
}
}  // namespace

// The scenes' seeds are the ones these tests were written with (the Lambert
// 600 mm frame failed at 0.030 mm before the four-term limb model), not picked
// to pass. At 600 mm other seeds' single frames can reach ~0.03 mm (docs/accuracy-and-speed.md,
// "Accuracy"): the next test holds the average over 12 of them.
TEST(Accuracy, BacklitAndShadedSpheresAtSeveralRanges) {
  for (sim::Look look : {sim::Look::backlit, sim::Look::lambert})
    for (double z : {250.0, 400.0, 600.0}) {
      const MultiSphereStats st = three_spheres(look, z);
      ASSERT_TRUE(st.all_found) << sim::to_string(look) << " z=" << z;
      EXPECT_EQ(st.pairs, 3);
      EXPECT_LE(st.max_distance_error_mm, 0.02) << sim::to_string(look) << " z=" << z;
    }
}

// One frame is three pairs; at 600 mm the range noise per sphere (~0.04 mm,
// near the Cramer-Rao bound of the scene, docs/accuracy-and-speed.md) lets single
// frames scatter past 0.02 mm. On average over fresh noise seeds (the same
// ones accuracy-report prints) the distances must stay within the target.
TEST(Accuracy, FarSpheresWithinTargetOnAverageOverNoiseSeeds) {
  for (sim::Look look : {sim::Look::lambert, sim::Look::backlit}) {
    const MultiSeedStats ms =
        multi_sphere_over_seeds(three_sphere_scene(look, 600), 12, EdgeMethod::improved_zernike, CenterMethod::cone);
    ASSERT_EQ(ms.frames_found, 12) << sim::to_string(look);
    std::printf("%s z=600, 12 seeds: mean distance error %.4f mm\n", sim::to_string(look), ms.mean_distance_error_mm);
    EXPECT_LE(ms.mean_distance_error_mm, 0.02) << sim::to_string(look);
  }
}

// The suite is registered twice (tests/eval/CMakeLists.txt): the second run
// must really be on the portable loop, or it proves nothing.
TEST(Accuracy, RunsOnTheMomentLoopItWasAskedFor) {
  const std::string loop = zernike::moment_loop();
  if (std::getenv("SPHERED_DISABLE_AVX2"))
    EXPECT_EQ(loop, "portable");
  else
    EXPECT_TRUE(loop == "portable" || loop == "avx2+fma") << loop;
}
