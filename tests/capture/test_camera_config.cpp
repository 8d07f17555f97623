#include <gtest/gtest.h>

#include "capture/camera_config.hpp"
#include "app/config.hpp"
#include "sphered/error.hpp"
#include "support/config_error.hpp"

using namespace sphered;

namespace {
const std::string kBase = R"(
calibration:
  camera_matrix: [[800, 0, 320], [0, 800, 240], [0, 0, 1]]
  image_size: [640, 480]
sphere:
  radius_mm: 12.5
)";
}  // namespace

using sphered::test_support::config_error_of;

TEST(CameraConfig, SimSceneKeys) {
  const Config c = parse_config(kBase + R"(
camera:
  backend: sim
  fps: 10
  sim:
    look: lambert
    background: 30
    foreground: 190
    lambert_ambient: 0.4
    blur_sigma_px: 1.2
    noise_sigma: 2.5
    salt_pepper: 0.001
    seed: 7
    supersample: 4
    spheres:
      - center_mm: [-20, 0, 300]
      - center_mm: [20, 5, 310]
        radius_mm: 10
    motion: {kind: circular, radius_mm: 5, period_s: 4}
    truth_jsonl: /tmp/truth.jsonl
)");
  const SimConfig& s = c.camera.sim;
  EXPECT_EQ(c.camera.backend, Backend::sim);
  EXPECT_DOUBLE_EQ(c.camera.fps, 10);
  EXPECT_EQ(s.scene.look, sim::Look::lambert);
  EXPECT_DOUBLE_EQ(s.scene.background, 30);
  EXPECT_DOUBLE_EQ(s.scene.foreground, 190);
  EXPECT_DOUBLE_EQ(s.scene.lambert_ambient, 0.4);
  EXPECT_DOUBLE_EQ(s.scene.blur_sigma_px, 1.2);
  EXPECT_DOUBLE_EQ(s.scene.noise.gaussian_sigma, 2.5);
  EXPECT_DOUBLE_EQ(s.scene.noise.salt_pepper_density, 0.001);
  EXPECT_EQ(s.scene.noise.seed, 7u);
  EXPECT_EQ(s.scene.supersample, 4);
  EXPECT_EQ(s.scene.size, cv::Size(640, 480));  // from the calibration
  EXPECT_DOUBLE_EQ(s.scene.camera.fx, 800);
  EXPECT_FALSE(s.use_own_calibration);
  ASSERT_EQ(s.scene.spheres.size(), 2u);
  EXPECT_EQ(s.scene.spheres[0].center_mm, cv::Vec3d(-20, 0, 300));
  EXPECT_DOUBLE_EQ(s.scene.spheres[1].radius_mm, 10);
  EXPECT_EQ(s.motion.kind, MotionKind::circular);
  EXPECT_DOUBLE_EQ(s.motion.radius_mm, 5);
  EXPECT_DOUBLE_EQ(s.motion.period_s, 4);
  EXPECT_EQ(s.truth_jsonl, "/tmp/truth.jsonl");
}

TEST(CameraConfig, SimRadiusDefaultsToSimThenSphereRadius) {
  Config c = parse_config(kBase + "camera:\n  sim:\n    spheres: [{center_mm: [0, 0, 300]}]\n");
  resolve_sim_radius(c.camera, c.pipeline.radius_mm);
  EXPECT_DOUBLE_EQ(c.camera.sim.scene.spheres[0].radius_mm, 12.5);

  c = parse_config(kBase + "camera:\n  sim:\n    radius_mm: 9\n    spheres: [{center_mm: [0, 0, 300]}]\n");
  resolve_sim_radius(c.camera, c.pipeline.radius_mm);
  EXPECT_DOUBLE_EQ(c.camera.sim.scene.spheres[0].radius_mm, 9);
}

TEST(CameraConfig, SimOwnCalibrationAndImageSize) {
  const Config c = parse_config(kBase + R"(
camera:
  sim:
    calibration:
      camera_matrix: [[400, 0, 160], [0, 400, 120], [0, 0, 1]]
      dist_coeffs: [-0.1, 0.01, 0, 0, 0]
    image_size: [320, 240]
)");
  EXPECT_TRUE(c.camera.sim.use_own_calibration);
  EXPECT_DOUBLE_EQ(c.camera.sim.scene.camera.fx, 400);
  EXPECT_DOUBLE_EQ(c.camera.sim.scene.camera.dist[0], -0.1);
  EXPECT_EQ(c.camera.sim.scene.size, cv::Size(320, 240));
}

TEST(CameraConfig, SimImageSizeMustMatchItsCalibration) {
  const std::string msg = config_error_of(kBase + "camera:\n  sim:\n    image_size: [320, 240]\n");
  EXPECT_NE(msg.find("camera.sim.image_size"), std::string::npos) << msg;
  EXPECT_NE(msg.find("640x480"), std::string::npos) << msg;
}

TEST(CameraConfig, SimErrorsNameTheKey) {
  std::string msg = config_error_of(kBase + "camera:\n  sim:\n    spherez: []\n");
  EXPECT_NE(msg.find("'camera.sim.spherez'"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  sim:\n    spheres: [{center_mm: [0, 0, -5]}]\n");
  EXPECT_NE(msg.find("camera.sim.spheres[0].center_mm"), std::string::npos) << msg;
  EXPECT_NE(msg.find("z must be > 0"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  sim:\n    spheres: [{radius_mm: 3}]\n");
  EXPECT_NE(msg.find("camera.sim.spheres[0].center_mm"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  sim:\n    look: shiny\n");
  EXPECT_NE(msg.find("bright | backlit | lambert"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  sim:\n    motion: {kind: linear}\n");
  EXPECT_NE(msg.find("camera.sim.motion.velocity_mm_s"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  sim:\n    motion: {kind: circular, period_s: 2}\n");
  EXPECT_NE(msg.find("camera.sim.motion.radius_mm"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  sim:\n    noise_sigma: -1\n");
  EXPECT_NE(msg.find("camera.sim.noise_sigma"), std::string::npos) << msg;
}

TEST(CameraConfig, LinearMotionKeys) {
  const Config c =
      parse_config(kBase + "camera:\n  sim:\n    motion: {kind: linear, velocity_mm_s: [5, -2, 0], travel_mm: 15}\n");
  EXPECT_EQ(c.camera.sim.motion.velocity_mm_s, cv::Vec3d(5, -2, 0));
  EXPECT_DOUBLE_EQ(c.camera.sim.motion.travel_mm, 15);
}

TEST(CameraConfig, HardwareKeysReachAravisAndV4l2) {
  const Config c = parse_config(kBase + R"(
camera:
  backend: v4l2
  fps: 12
  device: /dev/video3
  roi: [0, 0, 1280, 720]
  buffer_count: 6
  pixel_format: YUYV
  exposure_us: 5000
  gain_db: 3
  trigger: software
  gige: {packet_size: 8000, packet_timeout_ms: 40, frame_retention_ms: 300, socket_buffer_bytes: 33554432,
         packet_resend: false}
)");
  EXPECT_EQ(c.camera.v4l2.device, "/dev/video3");
  EXPECT_EQ(c.camera.aravis.device, "/dev/video3");
  EXPECT_EQ(c.camera.v4l2.width, 1280);
  EXPECT_EQ(c.camera.v4l2.height, 720);
  EXPECT_EQ(c.camera.v4l2.buffer_count, 6);
  EXPECT_EQ(c.camera.v4l2.pixel_format, "YUYV");
  EXPECT_DOUBLE_EQ(c.camera.v4l2.frame_rate_hz, 12);  // camera.fps when frame_rate_hz is absent
  EXPECT_DOUBLE_EQ(c.camera.aravis.exposure_us, 5000);
  EXPECT_DOUBLE_EQ(c.camera.aravis.gain_db, 3);
  EXPECT_EQ(c.camera.aravis.trigger, Trigger::software);
  EXPECT_EQ(c.camera.aravis.packet_size, 8000);
  EXPECT_EQ(c.camera.aravis.packet_timeout_ms, 40);
  EXPECT_EQ(c.camera.aravis.frame_retention_ms, 300);
  EXPECT_EQ(c.camera.aravis.socket_buffer_bytes, 33554432);
  EXPECT_FALSE(c.camera.aravis.packet_resend);
  // Resending is on unless switched off (tools/sphered-fake-camera/README.md switches it off).
  EXPECT_TRUE(parse_config(kBase).camera.aravis.packet_resend);
}

TEST(CameraConfig, HardwareKeyErrors) {
  std::string msg = config_error_of(kBase + "camera:\n  backend: v4l2\n  roi: [8, 0, 640, 480]\n");
  EXPECT_NE(msg.find("camera.roi"), std::string::npos) << msg;
  EXPECT_NE(msg.find("x and y must be 0"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  pixel_format: RGB3\n");
  EXPECT_NE(msg.find("camera.pixel_format"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  gige: {packet_size: 100}\n");
  EXPECT_NE(msg.find("camera.gige.packet_size"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  gige: {packet_resend: sometimes}\n");
  EXPECT_NE(msg.find("camera.gige.packet_resend"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  buffer_count: 1\n");
  EXPECT_NE(msg.find("camera.buffer_count"), std::string::npos) << msg;
  msg = config_error_of(kBase + "camera:\n  frame_timeout_ms: 0\n");
  EXPECT_NE(msg.find("camera.frame_timeout_ms"), std::string::npos) << msg;
}

TEST(CameraConfig, FolderBackendNeedsAPath) {
  const std::string msg = config_error_of(kBase + "camera:\n  backend: folder\n");
  EXPECT_NE(msg.find("camera.folder.path"), std::string::npos) << msg;
  const Config c = parse_config(kBase + "camera:\n  backend: folder\n  folder: {path: /data/run1, loop: false}\n");
  EXPECT_EQ(c.camera.folder.path, "/data/run1");
  EXPECT_FALSE(c.camera.folder.loop);
}
