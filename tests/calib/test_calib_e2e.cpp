// End to end: calibrate from rendered board views, write the calibration file,
// load it the way the daemon does, and measure the paper's 10 mm-step
// experiment (a 28 mm ball about 300 mm away, six frames) through Pipeline.
// The consecutive distances must stay within 0.01 mm of 10 mm.
#include <gtest/gtest.h>

#include <fstream>

#include "calib_views.hpp"
#include "calib/calibrate.hpp"
#include "app/config.hpp"
#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"

using namespace sphered;

namespace {

std::vector<cv::Vec3d> measure_steps(const CameraModel& measuring, const PipelineParams& params) {
  Pipeline pipe(measuring, params);
  std::vector<cv::Vec3d> out;
  for (int i = 0; i < 6; ++i) {
    sim::SceneSpec scene;
    scene.camera = calibtest::paper_camera();  // the real lens renders; `measuring` is what we believe
    scene.size = {2592, 1944};
    scene.spheres = {{cv::Vec3d(-25.0 + 10.0 * i, 12.0, 300.0), 14.0}};
    scene.blur_sigma_px = 1.2;
    scene.noise.gaussian_sigma = 2;
    scene.noise.seed = 500 + static_cast<std::uint64_t>(i);
    Frame f;
    f.image = sim::render_spheres(scene).image;
    f.meta.sequence = static_cast<std::uint64_t>(i);
    const Measurement m = pipe.measure(f);
    EXPECT_EQ(m.status, MeasureStatus::ok) << "frame " << i << ": " << m.error;
    if (m.spheres.size() != 1 || !m.spheres[0].valid) {
      ADD_FAILURE() << "frame " << i << ": expected one valid sphere";
      return {};
    }
    out.push_back(m.spheres[0].position_mm);
  }
  return out;
}

}  // namespace

TEST(CalibrationEndToEnd, TenMillimetreStepsWithTheCalibratedFileStayWithinTenMicrons) {
  const auto& files = calibtest::paper_views();
  const calib::ViewSet set = calib::load_views(files.dir, calibtest::paper_spec());
  const calib::CalibrationResult cal = calib::calibrate_views(set, calibtest::paper_spec(), {});
  const std::string dir = calibtest::scratch_dir("e2e");
  calib::write_yaml(dir + "/calibration.yaml", cal);
  std::ofstream(dir + "/sphered.yaml") << "calibration_file: calibration.yaml\nsphere:\n  radius_mm: 14\n";
  const Config cfg = load_config(dir + "/sphered.yaml");

  const std::vector<cv::Vec3d> p = measure_steps(cfg.calibration, cfg.pipeline);
  const std::vector<cv::Vec3d> ref = measure_steps(calibtest::paper_camera(), cfg.pipeline);
  ASSERT_EQ(p.size(), 6u);
  ASSERT_EQ(ref.size(), 6u);
  double worst = 0, worst_ref = 0;
  for (std::size_t i = 1; i < p.size(); ++i) {
    const double d = cv::norm(p[i] - p[i - 1]), d_ref = cv::norm(ref[i] - ref[i - 1]);
    std::printf("step %zu: %.5f mm with the calibrated file, %.5f mm with the true camera\n", i, d, d_ref);
    EXPECT_NEAR(d, 10.0, 0.01) << "step " << i;
    worst = std::max(worst, std::abs(d - 10));
    worst_ref = std::max(worst_ref, std::abs(d_ref - 10));
  }
  RecordProperty("worst_step_error_mm", std::to_string(worst));
  RecordProperty("worst_step_error_true_camera_mm", std::to_string(worst_ref));
}
