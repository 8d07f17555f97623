// sphered-register as a robot programmer runs it: a process, its exit code,
// its output and the registration: block it writes, on a simulated cell
// (sim_robot.hpp) in every pose convention, with bad input, and end to end
// from rendered frames through the measurement pipeline.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/imgcodecs.hpp>
#include <yaml-cpp/yaml.h>

#include "registration/registration_config.hpp"
#include "sim/renderer.hpp"
#include "sim_robot.hpp"
#include "sphered/config_section.hpp"
#include "support/temp_dir.hpp"
#include "support/tool_run.hpp"

using namespace sphered;
using namespace sphered::registration;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

namespace {

struct TempDir : test_support::TempDir {
  TempDir() : test_support::TempDir("sphered-register") {}
  std::string operator/(const std::string& f) const { return (path / f).string(); }
};

using test_support::slurp;
using test_support::ToolRun;

ToolRun run_tool(const TempDir& d, const std::string& args) {
  return test_support::run_tool(SPHERED_REGISTER_EXE, args, d.path.string());
}

std::string frame_name(std::size_t i) {
  char b[32];
  std::snprintf(b, sizeof b, "pose_%02zu.png", i);
  return b;
}

void write_poses(const std::string& path, PoseConvention c, const std::vector<Observation>& obs, bool frame_col) {
  std::ofstream f(path);
  f << "# simulated cell\nconvention: " << enum_name(kPoseConventionNames, c) << "\n";
  if (frame_col) f << "frame,";
  const auto cols = pose_columns(c);
  for (std::size_t k = 0; k < cols.size(); ++k) f << (k ? "," : "") << cols[k];
  f << "\n";
  f.precision(12);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (frame_col) f << frame_name(i) << ",";
    const auto v = from_flange_pose(c, obs[i].flange);
    for (std::size_t k = 0; k < v.size(); ++k) f << (k ? "," : "") << v[k];
    f << "\n";
  }
}

void write_jsonl(const std::string& path, const std::vector<Observation>& obs, bool with_sigma = true) {
  std::ofstream f(path);
  f.precision(12);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto& c = obs[i].sphere_cam_mm;
    f << R"({"frame": ")" << frame_name(i) << R"(", "seq": )" << i
      << R"(, "status": "ok", "spheres": [{"id": 0, "valid": true, )"
      << R"("position_mm": {"x": )" << c.x() << R"(, "y": )" << c.y() << R"(, "z": )" << c.z() << "}";
    if (with_sigma)
      f << R"(, "sigma_mm": {"x": )" << std::sqrt(obs[i].sphere_cov_mm2(0, 0)) << R"(, "y": )"
        << std::sqrt(obs[i].sphere_cov_mm2(1, 1)) << R"(, "z": )" << std::sqrt(obs[i].sphere_cov_mm2(2, 2)) << "}";
    f << R"(, "edge_points": 500}], "distances_mm": []})"
      << "\n";
  }
}

RegistrationConfig read_block(const std::string& path) {
  ConfigSection root(YAML::LoadFile(path), "");
  ConfigSection s = root.section("registration");
  return parse_registration_config(s);
}

// |error| / sigma of the six transform parameters, largest.
double worst_z(const sim_robot::Cell& cell, const RegistrationConfig& r) {
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = sim_robot::rotation_error(cell.R, r.R);
  e.tail<3>() = cell.t_mm - r.t_mm;
  double worst = 0;
  for (int k = 0; k < 6; ++k) worst = std::max(worst, std::abs(e(k)) / std::sqrt(r.covariance(k, k)));
  return worst;
}

const char* kRobotSigma = " --robot-sigma-mm 0.02 --robot-sigma-deg 0.005";

}  // namespace

TEST(RegisterTool, SolvesFlagsTheOutlierAndWritesABlockTheDaemonReads) {
  TempDir d;
  const auto cell = sim_robot::default_cell();
  std::mt19937 rng(21);
  auto obs = sim_robot::observe(cell, 20, {}, {}, rng);
  obs[4].flange.t_mm.z() += 1.5;  // a pose typed wrong
  write_poses(d / "poses.csv", PoseConvention::kuka, obs, true);
  write_jsonl(d / "frames.jsonl", obs);
  const ToolRun r = run_tool(d, "--poses " + d / "poses.csv" + " --measurements " + d / "frames.jsonl" + kRobotSigma +
                                    " --output " + d / "registration.yaml");
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  EXPECT_THAT(r.out, HasSubstr("poses: 20 in the file, 20 with a sphere, 19 used (convention kuka)"));
  // The outlier's line says so, and only its line.
  std::istringstream lines(r.out);
  int flagged = 0;
  for (std::string l; std::getline(lines, l);)
    if (l.find("OUTLIER") != std::string::npos) {
      ++flagged;
      EXPECT_THAT(l, HasSubstr("pose_04.png"));
    }
  EXPECT_EQ(flagged, 1);
  EXPECT_THAT(r.out, HasSubstr("camera frame in the robot's kuka notation: X="));
  EXPECT_THAT(r.out, HasSubstr("recommendation:"));
  const RegistrationConfig reg = read_block(d / "registration.yaml");
  ASSERT_TRUE(reg.enabled);
  EXPECT_LT(worst_z(cell, reg), 3.0);
  EXPECT_LT((reg.flange_offset_mm - cell.offset_mm).norm(), 0.1);
}

// The same poses in every convention (and matched by order, without a frame
// column) give the same transform.
TEST(RegisterTool, EveryConventionGivesTheSameTransform) {
  TempDir d;
  const auto cell = sim_robot::default_cell();
  std::mt19937 rng(22);
  const auto obs = sim_robot::observe(cell, 18, {}, {}, rng);
  write_jsonl(d / "frames.jsonl", obs);
  std::vector<RegistrationConfig> regs;
  for (auto c : {PoseConvention::kuka, PoseConvention::abb, PoseConvention::fanuc, PoseConvention::ur}) {
    const std::string name = enum_name(kPoseConventionNames, c);
    write_poses(d / (name + ".csv"), c, obs, c == PoseConvention::kuka);
    const ToolRun r = run_tool(d, "--poses " + d / (name + ".csv") + " --measurements " + d / "frames.jsonl" +
                                      kRobotSigma + " --output " + d / (name + ".yaml"));
    ASSERT_EQ(r.code, 0) << name << ": " << r.err;
    regs.push_back(read_block(d / (name + ".yaml")));
    EXPECT_LT(worst_z(cell, regs.back()), 3.0) << name;
  }
  for (std::size_t i = 1; i < regs.size(); ++i) {
    EXPECT_LT((regs[i].R - regs[0].R).cwiseAbs().maxCoeff(), 1e-9) << i;
    EXPECT_LT((regs[i].t_mm - regs[0].t_mm).norm(), 1e-6) << i;
  }
}

TEST(RegisterTool, BadInputIsExitTwoWithTheProblemNamed) {
  TempDir d;
  const auto cell = sim_robot::default_cell();
  std::mt19937 rng(23);
  const auto obs = sim_robot::observe(cell, 16, {}, {}, rng);
  write_poses(d / "poses.csv", PoseConvention::kuka, obs, true);
  write_jsonl(d / "frames.jsonl", obs);
  const std::string meas = " --measurements " + d / "frames.jsonl";
  auto expect_2 = [&](const std::string& args, const std::string& msg) {
    const ToolRun r = run_tool(d, args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.out << r.err;
    EXPECT_THAT(r.err, HasSubstr(msg)) << args;
  };
  // Unknown convention.
  { std::ofstream(d / "staubli.csv") << "convention: staubli\nX,Y,Z,A,B,C\n1,2,3,4,5,6\n"; }
  expect_2("--poses " + d / "staubli.csv" + meas,
           "convention 'staubli' is unknown: must be one of kuka | abb | fanuc | ur");
  // Mismatched counts: one pose missing.
  {
    auto fewer = obs;
    fewer.pop_back();
    write_poses(d / "fewer.csv", PoseConvention::kuka, fewer, true);
  }
  expect_2("--poses " + d / "fewer.csv" + meas, "mismatched counts: 15 poses in");
  // A frame name the measurements do not have.
  {
    std::string text = slurp(d / "poses.csv");
    text.replace(text.find("pose_03.png"), 11, "pose_99.png");
    std::ofstream(d / "renamed.csv") << text;
  }
  expect_2("--poses " + d / "renamed.csv" + meas, "frame 'pose_99.png' is not among the measured frames");
  // Too few poses.
  {
    const std::vector<Observation> five(obs.begin(), obs.begin() + 5);
    write_poses(d / "five.csv", PoseConvention::kuka, five, true);
    write_jsonl(d / "five.jsonl", five);
  }
  expect_2("--poses " + d / "five.csv" + " --measurements " + d / "five.jsonl", "too few poses: 5 usable");
  // Degenerate: every rotation about one axis.
  {
    sim_robot::PoseSpread one_axis;
    one_axis.single_axis = true;
    const auto deg = sim_robot::observe(cell, 16, {}, one_axis, rng);
    write_poses(d / "deg.csv", PoseConvention::kuka, deg, true);
    write_jsonl(d / "deg.jsonl", deg);
  }
  expect_2("--poses " + d / "deg.csv" + " --measurements " + d / "deg.jsonl",
           "degenerate poses: all flange rotations are about one axis");
  // Measurements without sigma_mm and no --camera-sigma-mm.
  write_jsonl(d / "nosigma.jsonl", obs, false);
  expect_2("--poses " + d / "poses.csv" + " --measurements " + d / "nosigma.jsonl",
           "has no sigma_mm: give --camera-sigma-mm");
  EXPECT_EQ(run_tool(d, "--poses " + d / "poses.csv" + " --measurements " + d / "nosigma.jsonl" +
                            " --camera-sigma-mm 0.02" + kRobotSigma)
                .code,
            0);
  // Not JSON Lines.
  { std::ofstream(d / "junk.jsonl") << "{\"frame\": \"pose_00.png\", \n"; }
  expect_2("--poses " + d / "poses.csv" + " --measurements " + d / "junk.jsonl",
           "junk.jsonl:1: not a sphered JSON Lines record");
  // Arguments.
  expect_2("--poses " + d / "poses.csv", "give exactly one of --measurements FILE or --frames DIR");
  expect_2("--poses " + d / "poses.csv" + meas + " --robot-sigma-mm -1", "--robot-sigma-mm '-1': must be a number");
  expect_2("--bogus", "unknown argument '--bogus'");
}

// End to end: the sphere rendered at each pose (the simulator's exact
// silhouette, blur 1 px, noise 2 grey levels), measured by the tool itself
// through the pipeline of a sphered config (--frames), solved.
TEST(RegisterTool, RenderedFramesEndToEnd) {
  TempDir d;
  const auto cell = sim_robot::default_cell();
  sim_robot::Noise noise;
  noise.cam_xy_mm = noise.cam_z_mm = 0;  // the camera's noise is the renderer's, measured by the pipeline
  sim_robot::PoseSpread spread;
  spread.x_mm = 80;
  spread.y_mm = 60;
  spread.zmin_mm = 300;
  spread.zmax_mm = 450;
  std::mt19937 rng(31);
  std::vector<Eigen::Vector3d> truth;
  const auto obs = sim_robot::observe(cell, 16, noise, spread, rng, &truth);
  fs::create_directories(d.path / "frames");
  for (std::size_t i = 0; i < obs.size(); ++i) {
    sim::SceneSpec s;
    s.camera = sim::paper_camera();
    s.spheres = {{cv::Vec3d(truth[i].x(), truth[i].y(), truth[i].z()), 14}};
    s.blur_sigma_px = 1.0;
    s.noise.gaussian_sigma = 2;
    s.noise.seed = static_cast<std::uint64_t>(100 + i);
    ASSERT_TRUE(cv::imwrite((d.path / "frames" / frame_name(i)).string(), sim::render_spheres(s).image));
  }
  write_poses(d / "poses.csv", PoseConvention::fanuc, obs, true);
  {
    std::ofstream cfg(d / "sphered.yaml");
    cfg << "calibration:\n  camera_matrix: [[2303.012, 0, 1344.870], [0, 2303.633, 1010.973], [0, 0, 1]]\n"
           "  dist_coeffs: [-0.123, 0.132, -0.000382, -0.000755, 0.027]\n  image_size: [2592, 1944]\n"
           "sphere:\n  radius_mm: 14\n";
  }
  const ToolRun r = run_tool(d, "--poses " + d / "poses.csv" + " --frames " + (d.path / "frames").string() +
                                    " --config " + d / "sphered.yaml" + kRobotSigma + " --output " + d / "reg.yaml");
  ASSERT_EQ(r.code, 0) << r.err << r.out;
  std::cout << r.out;
  EXPECT_THAT(r.out, HasSubstr("poses: 16 in the file, 16 with a sphere, 16 used (convention fanuc)"));
  const RegistrationConfig reg = read_block(d / "reg.yaml");
  EXPECT_LT(worst_z(cell, reg), 3.0);
  EXPECT_LT((reg.flange_offset_mm - cell.offset_mm).norm(), 0.2);
}
