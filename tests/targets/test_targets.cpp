// The targets layer: matching by mutual distances, the weighted pose and its
// covariance, outliers, the scale error, the config checks and stable ids.
// Fixed seeds throughout; the truth is used only to check.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <yaml-cpp/yaml.h>

#include "sphered/config_section.hpp"
#include "sphered/error.hpp"
#include "targets/identify.hpp"
#include "targets/target_match.hpp"
#include "targets/target_pose.hpp"
#include "targets/target_spec.hpp"

#include "support/target_specs.hpp"

namespace sphered {
namespace {

// Three test targets with distinct distances (no two within 2 x 0.3 mm).
using test_support::five_ball;
using test_support::four_ball;
using test_support::three_ball;

cv::Matx33d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  double q[4] = {n(rng), n(rng), n(rng), n(rng)};
  const double s = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= s;
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
          2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
          2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
}

// A covariance like a sphere measurement's: small across the line of sight,
// several times larger along it.
cv::Matx33d ray_covariance(const cv::Vec3d& p, double across, double along) {
  const cv::Vec3d u = p / cv::norm(p);
  const cv::Matx33d uu = u * u.t();
  return across * across * (cv::Matx33d::eye() - uu) + along * along * uu;
}

cv::Vec3d sample(std::mt19937& rng, const cv::Matx33d& C) {
  cv::Mat L;
  cv::Mat Cm(C);
  cv::Mat evals, evecs;
  cv::eigen(Cm, evals, evecs);
  std::normal_distribution<double> n(0, 1);
  cv::Vec3d z;
  for (int i = 0; i < 3; ++i) z[i] = n(rng) * std::sqrt(std::max(0.0, evals.at<double>(i)));
  cv::Vec3d out;
  for (int i = 0; i < 3; ++i)
    out[i] = evecs.at<double>(0, i) * z[0] + evecs.at<double>(1, i) * z[1] + evecs.at<double>(2, i) * z[2];
  return out;
}

struct Scene {
  std::vector<MeasuredSphere> spheres;
  std::vector<int> truth;  // per target sphere: index in spheres or -1
};

// The target at (R, t), every sphere measured with noise, in shuffled order.
Scene place(const TargetSpec& T, const cv::Matx33d& R, const cv::Vec3d& t, std::mt19937& rng, double across = 0.004,
            double along = 0.03, int missing = -1, int id_base = 0) {
  Scene s;
  std::vector<int> order;
  for (int k = 0; k < static_cast<int>(T.spheres_mm.size()); ++k)
    if (k != missing) order.push_back(k);
  std::shuffle(order.begin(), order.end(), rng);
  s.truth.assign(T.spheres_mm.size(), -1);
  for (int k : order) {
    const cv::Vec3d p = R * T.spheres_mm[static_cast<std::size_t>(k)] + t;
    const cv::Matx33d C = ray_covariance(p, across, along);
    s.truth[static_cast<std::size_t>(k)] = static_cast<int>(s.spheres.size());
    s.spheres.push_back({id_base + static_cast<int>(s.spheres.size()), p + sample(rng, C), C});
  }
  return s;
}

cv::Vec3d rotation_error(const cv::Matx33d& est, const cv::Matx33d& truth) {
  // est = exp([w]x) truth  ->  w from est * truth^T
  cv::Vec3d w;
  cv::Rodrigues(cv::Mat(est * truth.t()), w);
  return w;
}

TEST(TargetPose, ExactDataGivesTheExactPose) {
  std::mt19937 rng(1);
  const TargetSpec T = five_ball();
  for (int trial = 0; trial < 20; ++trial) {
    const cv::Matx33d R = random_rotation(rng);
    const cv::Vec3d t(10.0 * trial - 100, 20, 400);
    std::vector<cv::Vec3d> Q;
    std::vector<cv::Matx33d> C;
    for (const auto& P : T.spheres_mm) Q.push_back(R * P + t), C.push_back(ray_covariance(R * P + t, 0.004, 0.03));
    const PoseFit f = fit_pose(T.spheres_mm, Q, C, 0);
    ASSERT_TRUE(f.ok) << f.reason;
    EXPECT_LT(cv::norm(rotation_error(f.pose.rotation, R)), 1e-9);
    EXPECT_LT(cv::norm(f.pose.translation_mm - t), 1e-8);
    EXPECT_LT(f.chi2, 1e-12);
  }
}

// The covariance is honest: over many noise draws the pose error normalised
// by the reported covariance has the spread of a unit normal per parameter,
// and the weighted pose beats the closed form it starts from.
TEST(TargetPose, CovarianceIsHonestAndWeightingHelps) {
  std::mt19937 rng(7);
  const TargetSpec T = four_ball();
  std::array<double, 6> z2{};
  double m2 = 0, err_w = 0, err_u = 0;
  const int trials = 600;
  for (int trial = 0; trial < trials; ++trial) {
    const cv::Matx33d R = random_rotation(rng);
    const cv::Vec3d t(60 * std::sin(trial), 40 * std::cos(trial), 350);
    std::vector<cv::Vec3d> Q;
    std::vector<cv::Matx33d> C;
    for (const auto& P : T.spheres_mm) {
      const cv::Vec3d p = R * P + t;
      C.push_back(ray_covariance(p, 0.004, 0.04));
      Q.push_back(p + sample(rng, C.back()));
    }
    const PoseFit f = fit_pose(T.spheres_mm, Q, C, 0);
    ASSERT_TRUE(f.ok);
    cv::Matx<double, 6, 1> e;
    const cv::Vec3d w = rotation_error(f.pose.rotation, R);
    for (int i = 0; i < 3; ++i) e(i) = w[i], e(i + 3) = f.pose.translation_mm[i] - t[i];
    for (int i = 0; i < 6; ++i) z2[static_cast<std::size_t>(i)] += e(i) * e(i) / f.pose.covariance(i, i);
    m2 += (e.t() * f.pose.covariance.inv() * e)(0);
    err_w += cv::norm(f.pose.translation_mm - t);
    // Unweighted closed form for comparison (all covariances equal).
    std::vector<cv::Matx33d> I(C.size(), cv::Matx33d::eye() * 1e-4);
    const PoseFit u = fit_pose(T.spheres_mm, Q, I, 0);
    err_u += cv::norm(u.pose.translation_mm - t);
  }
  std::printf("  normalised error RMS per parameter (rot x y z, t x y z):");
  for (int i = 0; i < 6; ++i) std::printf(" %.3f", std::sqrt(z2[static_cast<std::size_t>(i)] / trials));
  std::printf("\n  6-dof chi2 mean %.2f; mean |t error| weighted %.4f mm, closed form %.4f mm\n", m2 / trials,
              err_w / trials, err_u / trials);
  for (int i = 0; i < 6; ++i) {
    const double rms = std::sqrt(z2[static_cast<std::size_t>(i)] / trials);
    EXPECT_GT(rms, 0.9) << "parameter " << i;
    EXPECT_LT(rms, 1.1) << "parameter " << i;
  }
  EXPECT_NEAR(m2 / trials, 6.0, 0.5);  // chi2 with 6 dof
  EXPECT_LT(err_w, 0.8 * err_u) << "weighted " << err_w / trials << " vs unweighted " << err_u / trials << " mm";
}

TEST(TargetPose, QuaternionAndEulerAgainstHandComputedCase) {
  TargetPose p;
  // Rz(90 deg): x -> y.
  p.rotation = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  auto q = p.quaternion();
  EXPECT_NEAR(q[0], std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(q[3], std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(q[1], 0, 1e-12);
  auto e = p.euler_zyx_deg();
  EXPECT_NEAR(e[0], 90, 1e-9);
  EXPECT_NEAR(e[1], 0, 1e-9);
  EXPECT_NEAR(e[2], 0, 1e-9);
  // Rz(30) Ry(20) Rx(10), composed by hand from the three matrices.
  const double a = 30 * CV_PI / 180, b = 20 * CV_PI / 180, c = 10 * CV_PI / 180;
  const cv::Matx33d Rz(std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1);
  const cv::Matx33d Ry(std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b));
  const cv::Matx33d Rx(1, 0, 0, 0, std::cos(c), -std::sin(c), 0, std::sin(c), std::cos(c));
  p.rotation = Rz * Ry * Rx;
  e = p.euler_zyx_deg();
  EXPECT_NEAR(e[0], 30, 1e-9);
  EXPECT_NEAR(e[1], 20, 1e-9);
  EXPECT_NEAR(e[2], 10, 1e-9);
  // 180 degrees about x: w = 0, x = 1.
  p.rotation = {1, 0, 0, 0, -1, 0, 0, 0, -1};
  q = p.quaternion();
  EXPECT_NEAR(std::abs(q[1]), 1, 1e-12);
  EXPECT_NEAR(q[0], 0, 1e-12);
}

TEST(TargetMatch, AnyRotationShuffledOrderMissingBallAndExtraBlobs) {
  std::mt19937 rng(3);
  for (const TargetSpec& T : {three_ball(), four_ball(), five_ball()}) {
    const int n = static_cast<int>(T.spheres_mm.size());
    for (int trial = 0; trial < 200; ++trial) {
      const cv::Matx33d R = random_rotation(rng);
      const int missing = (n > 3 && trial % 2) ? trial % n : -1;
      Scene s = place(T, R, {0, 0, 400}, rng, 0.004, 0.03, missing);
      // Extra blobs: reflections and stray spheres anywhere nearby.
      std::uniform_real_distribution<double> u(-120, 120);
      const int extras = trial % 3;
      for (int e = 0; e < extras; ++e)
        s.spheres.push_back(
            {100 + e, cv::Vec3d(u(rng), u(rng), 400 + u(rng)), ray_covariance({0, 0, 400}, 0.004, 0.03)});
      const TargetMatch m = match_target(T, s.spheres);
      ASSERT_FALSE(m.ambiguous) << T.name << " trial " << trial;
      ASSERT_EQ(m.matched, missing >= 0 ? n - 1 : n) << T.name << " trial " << trial;
      for (int k = 0; k < n; ++k) EXPECT_EQ(m.index[static_cast<std::size_t>(k)], s.truth[static_cast<std::size_t>(k)]);
    }
  }
}

TEST(TargetMatch, TwoTargetsInOneFrame) {
  std::mt19937 rng(5);
  const std::vector<TargetSpec> targets{four_ball(), five_ball()};
  ASSERT_EQ(check_targets(targets), "");
  for (int trial = 0; trial < 100; ++trial) {
    Scene a = place(targets[0], random_rotation(rng), {-80, 0, 420}, rng);
    Scene b = place(targets[1], random_rotation(rng), {90, 10, 380}, rng, 0.004, 0.03, trial % 5);
    std::vector<MeasuredSphere> all = a.spheres;
    for (auto& s : b.spheres) all.push_back(s);
    const auto m = match_targets(targets, all);
    ASSERT_EQ(m.size(), 2u);
    for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ(m[0].index[k], a.truth[k]);
    for (std::size_t k = 0; k < 5; ++k)
      EXPECT_EQ(m[1].index[k], b.truth[k] < 0 ? -1 : b.truth[k] + static_cast<int>(a.spheres.size()));
  }
}

TEST(TargetMatch, TwoSpheresGiveADistanceButNoIdentities) {
  std::mt19937 rng(11);
  const TargetSpec T = four_ball();
  Scene s = place(T, random_rotation(rng), {0, 0, 400}, rng);
  std::vector<MeasuredSphere> two{s.spheres[static_cast<std::size_t>(s.truth[0])],
                                  s.spheres[static_cast<std::size_t>(s.truth[3])]};
  const TargetMatch m = match_target(T, two);
  EXPECT_EQ(m.matched, 2);
  EXPECT_TRUE(m.ambiguous);
  EXPECT_TRUE(m.distance_only);
  const TargetResult r = solve_target(T, m, two);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.reason.find("2 spheres"), std::string::npos);
  for (const auto& sm : r.spheres) EXPECT_EQ(sm.id, -1);
  EXPECT_TRUE(std::isfinite(r.scale_error_ppm));
}

TEST(TargetSolve, MovedSphereIsLeftOutAndReported) {
  std::mt19937 rng(13);
  const TargetSpec T = five_ball();
  for (int trial = 0; trial < 40; ++trial) {
    const cv::Matx33d R = random_rotation(rng);
    const cv::Vec3d t(0, 0, 400);
    Scene s = place(T, R, t, rng);
    const int moved = trial % 5;
    // 0.25 mm: far beyond the noise (0.004 / 0.03 mm), well inside the
    // matching tolerance, so it is matched and must be caught by the pose.
    s.spheres[static_cast<std::size_t>(s.truth[static_cast<std::size_t>(moved)])].position_mm += cv::Vec3d(0.25, 0, 0);
    const TargetMatch m = match_target(T, s.spheres);
    ASSERT_EQ(m.matched, 5);
    const TargetResult r = solve_target(T, m, s.spheres);
    ASSERT_TRUE(r.valid) << r.reason;
    EXPECT_EQ(r.spheres_used, 4);
    EXPECT_TRUE(r.spheres[static_cast<std::size_t>(moved)].outlier);
    EXPECT_NE(r.reason.find("sphere " + std::to_string(moved) + " moved or damaged"), std::string::npos) << r.reason;
    EXPECT_GT(r.spheres[static_cast<std::size_t>(moved)].residual_sigma, T.outlier_sigma);
    EXPECT_LT(cv::norm(r.pose.translation_mm - t), 0.1);
  }
}

TEST(TargetSolve, CleanTargetsKeepEverySphere) {
  std::mt19937 rng(17);
  int false_alarms = 0, runs = 0;
  for (const TargetSpec& T : {four_ball(), five_ball()}) {
    for (int trial = 0; trial < 200; ++trial) {
      Scene s = place(T, random_rotation(rng), {0, 0, 400}, rng);
      const TargetResult r = solve_target(T, match_target(T, s.spheres), s.spheres);
      ASSERT_TRUE(r.valid) << r.reason;
      false_alarms += r.spheres_used < static_cast<int>(T.spheres_mm.size());
      ++runs;
    }
  }
  // At 4 sigma with 3 dof a false alarm has probability ~3e-3 per sphere.
  EXPECT_LE(false_alarms, 6) << "of " << runs;
}

TEST(TargetSolve, MovedSphereOfAThreeBallTargetInvalidatesIt) {
  std::mt19937 rng(19);
  const TargetSpec T = three_ball();
  const cv::Matx33d R = random_rotation(rng);
  Scene s = place(T, R, {0, 0, 400}, rng);
  // 0.2 mm toward sphere 1: their distance shrinks by 0.2 mm (a move
  // perpendicular to the target's lines would change no distance and no rigid
  // fit could see it).
  s.spheres[static_cast<std::size_t>(s.truth[0])].position_mm += R * cv::Vec3d(0.2, 0, 0);
  const TargetMatch m = match_target(T, s.spheres);
  ASSERT_EQ(m.matched, 3);
  const TargetResult r = solve_target(T, m, s.spheres);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.reason.find("cannot be told which"), std::string::npos) << r.reason;
}

TEST(TargetSolve, SpheresWithoutUncertaintyTakeNoPartInAPose) {
  std::mt19937 rng(23);
  const TargetSpec T = four_ball();
  Scene s = place(T, random_rotation(rng), {0, 0, 400}, rng);
  s.spheres[0].cov.reset();
  s.spheres[1].cov.reset();
  const TargetMatch m = match_target(T, s.spheres);
  EXPECT_EQ(m.matched, 4);
  const TargetResult r = solve_target(T, m, s.spheres);
  EXPECT_FALSE(r.valid);
  EXPECT_NE(r.reason.find("no uncertainty"), std::string::npos) << r.reason;
  s.spheres[1].cov = ray_covariance(s.spheres[1].position_mm, 0.004, 0.03);
  const TargetResult r3 = solve_target(T, match_target(T, s.spheres), s.spheres);
  EXPECT_TRUE(r3.valid) << r3.reason;
  EXPECT_EQ(r3.spheres_used, 3);
  EXPECT_NE(r3.reason.find("without uncertainty left out"), std::string::npos) << r3.reason;
}

TEST(TargetScale, ScaledMeasurementGivesItsPpmAndTheAlarm) {
  std::mt19937 rng(29);
  const TargetSpec T = four_ball();
  Scene s = place(T, random_rotation(rng), {0, 0, 400}, rng, 0, 0);
  for (auto& m : s.spheres) m.position_mm *= 1.0 + 800e-6, m.cov = cv::Matx33d::eye() * 1e-6;
  const TargetMatch m = match_target(T, s.spheres);
  const auto [e, sg] = scale_error_ppm(T, m.index, s.spheres);
  EXPECT_NEAR(e, 800, 1);
  EXPECT_GT(sg, 0);
}

std::vector<TargetSpec> parse(const std::string& yaml) {
  ConfigSection root(YAML::Load(yaml), "");
  return parse_targets(root);
}

std::string config_error(const std::string& yaml) {
  try {
    parse(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(TargetConfig, ParsesAndChecks) {
  const auto t = parse(
      "targets:\n"
      "  - name: plate\n"
      "    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n"
      "    max_scale_error_ppm: 300\n");
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].name, "plate");
  EXPECT_EQ(t[0].spheres_mm.size(), 3u);
  EXPECT_EQ(t[0].max_scale_error_ppm, 300);
  EXPECT_TRUE(parse("other: 1\n").empty());
}

TEST(TargetConfig, BadInputNamesKeyValueAndRule) {
  std::string e = config_error("targets:\n  - name: a\n    spheres: [[0, 0, 0], [70, 0, 0]]\n");
  EXPECT_NE(e.find("targets[0].spheres"), std::string::npos) << e;
  EXPECT_NE(e.find("at least 3"), std::string::npos) << e;
  // Equilateral: every sphere looks like every other.
  e = config_error("targets:\n  - name: a\n    spheres: [[0, 0, 0], [60, 0, 0], [30, 51.9615, 0]]\n");
  EXPECT_NE(e.find("ambiguous"), std::string::npos) << e;
  // Two targets of the same geometry (one rotated): cannot be told apart.
  e = config_error(
      "targets:\n"
      "  - name: a\n    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n"
      "  - name: b\n    spheres: [[0, 0, 10], [0, 70, 10], [-48, 15, 10]]\n");
  EXPECT_NE(e.find("targets 'a' and 'b' are ambiguous"), std::string::npos) << e;
  EXPECT_NE(e.find("targets[1].spheres"), std::string::npos) << e;
  e = config_error("targets:\n  - name: a\n    spheres: [[0, 0, 0], [70, 0, 0], [140, 0.1, 0]]\n");
  EXPECT_NE(e.find("one line"), std::string::npos) << e;
  e = config_error("targets:\n  - name: 'a b'\n    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n");
  EXPECT_NE(e.find("targets[0].name"), std::string::npos) << e;
  e = config_error("targets:\n  - name: a\n    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n    colour: red\n");
  EXPECT_NE(e.find("targets[0].colour"), std::string::npos) << e;
  e = config_error("targets:\n  - name: a\n    spheres: [[0, 0, 0], [70, 0, x], [15, 48, 0]]\n");
  EXPECT_NE(e.find("finite numbers"), std::string::npos) << e;
  e = config_error(
      "targets:\n"
      "  - name: a\n    spheres: [[0, 0, 0], [70, 0, 0], [15, 48, 0]]\n"
      "  - name: a\n    spheres: [[0, 0, 0], [83, 0, 0], [20, 62, 0], [50, 25, 40]]\n");
  EXPECT_NE(e.find("unique"), std::string::npos) << e;
}

// --- Stable ids through the Identifier ------------------------------------

SphereResult sphere_at(const cv::Vec3d& p) {
  SphereResult s;
  s.valid = true;
  s.position_mm = p;
  s.center_px = {1000 + 2300 * p[0] / p[2], 1000 + 2300 * p[1] / p[2]};
  s.ellipse.a = s.ellipse.b = 2300 * 14 / p[2];
  return s;
}

std::vector<int> ids_by_truth(const Measurement& m, const std::vector<cv::Vec3d>& truth) {
  std::vector<int> out;
  for (const auto& p : truth) {
    int id = -1;
    for (const auto& s : m.spheres)
      if (cv::norm(s.position_mm - p) < 1e-9) id = s.id;
    out.push_back(id);
  }
  return out;
}

TEST(Identify, IdsFollowTheSpheresWhenTheyCrossInTheImage) {
  Identifier ids(IdentifyParams{{}, 14.0});
  // Two spheres swap sides over 40 frames (as a target rotated by 180 deg
  // about the view axis would): ids stay with the spheres.
  std::vector<int> first;
  for (int f = 0; f <= 40; ++f) {
    const double a = CV_PI * f / 40;
    const std::vector<cv::Vec3d> truth{{-60 * std::cos(a), -60 * std::sin(a), 400},
                                       {60 * std::cos(a), 60 * std::sin(a), 400}};
    Measurement m;
    m.spheres = {sphere_at(truth[1]), sphere_at(truth[0])};
    ids.identify(m);
    const auto got = ids_by_truth(m, truth);
    if (f == 0) {
      EXPECT_EQ(got, (std::vector<int>{0, 1}));  // a first frame: left to right
      first = got;
    }
    EXPECT_EQ(got, first) << "frame " << f;
    ASSERT_EQ(m.distances.size(), 1u);
    EXPECT_EQ(m.distances[0].a, 0);
    EXPECT_EQ(m.distances[0].b, 1);
    EXPECT_NEAR(m.distances[0].d_mm, 120, 1e-9);
  }
}

TEST(Identify, NewSphereGetsTheLowestFreeId) {
  Identifier ids(IdentifyParams{{}, 14.0});
  const cv::Vec3d A{-100, 0, 400}, B{0, 0, 400}, C{100, 0, 400};
  Measurement m;
  m.spheres = {sphere_at(A), sphere_at(B), sphere_at(C)};
  ids.identify(m);
  EXPECT_EQ(ids_by_truth(m, {A, B, C}), (std::vector<int>{0, 1, 2}));
  Measurement m2;  // the left one is gone: the others keep their ids
  m2.spheres = {sphere_at(B), sphere_at(C)};
  ids.identify(m2);
  EXPECT_EQ(ids_by_truth(m2, {B, C}), (std::vector<int>{1, 2}));
  Measurement m3;  // a new one far right takes the free id 0
  const cv::Vec3d D{200, 0, 400};
  m3.spheres = {sphere_at(D), sphere_at(B), sphere_at(C)};
  ids.identify(m3);
  EXPECT_EQ(ids_by_truth(m3, {B, C, D}), (std::vector<int>{1, 2, 0}));
  ASSERT_EQ(m3.spheres.size(), 3u);
  EXPECT_EQ(m3.spheres[0].id, 0);  // sorted by id
}

TEST(Identify, TargetSpheresGetTheirGeometryIdsWhateverTheRotation) {
  std::mt19937 rng(31);
  const std::vector<TargetSpec> targets{four_ball(), three_ball()};
  ASSERT_EQ(check_targets(targets), "");
  Identifier ids(IdentifyParams{targets, 14.0});
  for (int f = 0; f < 50; ++f) {
    const cv::Matx33d R = random_rotation(rng);  // jumps between frames: no continuity to lean on
    const cv::Matx33d R2 = random_rotation(rng);
    std::vector<cv::Vec3d> truth;
    for (const auto& P : targets[0].spheres_mm) truth.push_back(R * P + cv::Vec3d(-90, 0, 450));
    for (const auto& P : targets[1].spheres_mm) truth.push_back(R2 * P + cv::Vec3d(90, 0, 450));
    Measurement m;
    std::vector<std::size_t> order(truth.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    for (std::size_t i : order) m.spheres.push_back(sphere_at(truth[i]));
    m.spheres.push_back(sphere_at({0, 150, 500}));  // a stray sphere
    ids.identify(m);
    const auto got = ids_by_truth(m, truth);
    for (int k = 0; k < 7; ++k) EXPECT_EQ(got[static_cast<std::size_t>(k)], k) << "frame " << f;
    EXPECT_EQ(ids_by_truth(m, {{0, 150, 500}})[0], 7);  // above the targets' ids
    ASSERT_EQ(m.targets.size(), 2u);
    EXPECT_EQ(m.targets[0].spheres_matched, 4);
    EXPECT_EQ(m.targets[1].spheres_matched, 3);
    EXPECT_EQ(m.spheres[0].target, 0);
    EXPECT_EQ(m.spheres[4].target, 1);
    EXPECT_EQ(m.spheres[4].target_sphere, 0);
  }
}

}  // namespace
}  // namespace sphered

namespace sphered {
namespace {

// The calibration self-check through the Identifier: a camera that measures
// every distance 1500 ppm long raises the alarm once the window holds 10
// frames, and only then; a correct one never does.
TEST(Identify, RunningScaleErrorRaisesTheAlarmAfterTenFrames) {
  for (const double scale_ppm : {1500.0, 0.0}) {
    TargetSpec T = four_ball();
    T.max_scale_error_ppm = 1000;
    Identifier ids(IdentifyParams{{T}, 14.0});
    std::mt19937 rng(37);
    for (int f = 0; f < 30; ++f) {
      const cv::Matx33d R = random_rotation(rng);
      Measurement m;
      for (const auto& P : T.spheres_mm)
        m.spheres.push_back(sphere_at((R * P + cv::Vec3d(0, 0, 450)) * (1 + scale_ppm * 1e-6)));
      ids.identify(m);
      ASSERT_EQ(m.targets.size(), 1u);
      const TargetResult& r = m.targets[0];
      EXPECT_NEAR(r.scale_error_ppm, scale_ppm, 1) << "frame " << f;
      EXPECT_NEAR(r.running_scale_error_ppm, scale_ppm, 1) << "frame " << f;
      EXPECT_EQ(r.scale_alarm, scale_ppm > 0 && f >= 9) << "frame " << f;
    }
  }
}

}  // namespace
}  // namespace sphered

namespace sphered {
namespace {

TEST(SphereCovariance, RayModelFromPerAxisSigmaRestoresTheCorrelation) {
  // Off-axis sphere, range sigma 10x the transverse one: the per-axis sigmas
  // of the true covariance give it back.
  const cv::Vec3d p(150, -90, 320);
  const cv::Vec3d n = p / cv::norm(p);
  const cv::Matx33d C = 0.003 * 0.003 * (cv::Matx33d::eye() - n * n.t()) + 0.03 * 0.03 * (n * n.t());
  const cv::Vec3d sigma(std::sqrt(C(0, 0)), std::sqrt(C(1, 1)), std::sqrt(C(2, 2)));
  const auto R = covariance_from_axis_sigma(p, sigma);
  ASSERT_TRUE(R);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) EXPECT_NEAR((*R)(i, j), C(i, j), 1e-9) << i << "," << j;
  EXPECT_FALSE(covariance_from_axis_sigma(p, {std::nan(""), 0.01, 0.01}));
  EXPECT_FALSE(covariance_from_axis_sigma({0, 0, 0}, {0.01, 0.01, 0.01}));
  // On the axis: transverse x, y and range z exactly.
  const auto A = covariance_from_axis_sigma({0, 0, 300}, {0.002, 0.002, 0.02});
  ASSERT_TRUE(A);
  EXPECT_NEAR((*A)(0, 0), 4e-6, 1e-12);
  EXPECT_NEAR((*A)(2, 2), 4e-4, 1e-12);
  EXPECT_NEAR((*A)(0, 2), 0, 1e-12);
}

}  // namespace
}  // namespace sphered

namespace sphered {
namespace {

// Spheres that carry their per-axis sigma (SphereResult::sigma_mm) take part
// in the pose; the pose is the truth's on exact positions.
TEST(Identify, SpheresWithSigmaGiveAValidPose) {
  std::mt19937 rng(41);
  const TargetSpec T = five_ball();
  Identifier ids(IdentifyParams{{T}, 14.0});
  for (int f = 0; f < 20; ++f) {
    const cv::Matx33d R = random_rotation(rng);
    const cv::Vec3d t(30, -20, 420);
    Measurement m;
    for (const auto& P : T.spheres_mm) {
      SphereResult s = sphere_at(R * P + t);
      s.sigma_mm = {0.004, 0.004, 0.03};
      m.spheres.push_back(s);
    }
    m.spheres[2].sigma_mm[1] = std::numeric_limits<double>::quiet_NaN();  // one without: left out, said so
    ids.identify(m);
    const TargetResult& r = m.targets.at(0);
    ASSERT_TRUE(r.valid) << r.reason;
    EXPECT_EQ(r.spheres_used, 4);
    EXPECT_NE(r.reason.find("without uncertainty"), std::string::npos) << r.reason;
    EXPECT_LT(cv::norm(r.pose.translation_mm - t), 1e-6);
    EXPECT_LT(cv::norm(rotation_error(r.pose.rotation, R)), 1e-8);
    EXPECT_GT(r.pose.sigma_translation_mm()[2], 0);
  }
}

}  // namespace
}  // namespace sphered
