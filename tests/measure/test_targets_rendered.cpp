// Rigid targets through the whole pipeline on rendered frames (issue #12):
// three-, four- and five-ball targets at random poses (any rotation about the
// view axis, tilts up to 60 degrees), with a missing ball, a reflection blob,
// two targets in one frame; and ids that stay with their spheres while a
// target turns, without targets configured. Fixed seeds; the renderer's truth
// is used only to check (and to keep generated poses free of overlapping
// silhouettes, which is scene generation, not measurement).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <array>
#include <random>

#include <opencv2/calib3d.hpp>

#include <gtest/gtest.h>

#include "measure/pipeline.hpp"
#include "sim/renderer.hpp"
#include "sim/target_scene.hpp"
#include "support/frames.hpp"
#include "support/target_specs.hpp"
#include "targets/target_spec.hpp"

using namespace sphered;
using sphered::test_support::frame_of;

namespace {

constexpr double kRadius = 8.0;  // mm

using test_support::five_ball;
using test_support::four_ball;
using test_support::three_ball;

cv::Vec3d centroid(const TargetSpec& t) {
  cv::Vec3d c(0, 0, 0);
  for (const auto& p : t.spheres_mm) c += p;
  return c / static_cast<double>(t.spheres_mm.size());
}

sim::SceneSpec base_scene(std::uint64_t seed) {
  sim::SceneSpec s;
  s.camera = sim::paper_camera();
  s.size = {2592, 1944};
  s.blur_sigma_px = 1.0;
  s.noise.gaussian_sigma = 2;
  s.noise.seed = seed;
  return s;
}

struct Placed {
  std::size_t target;
  int sphere;         // index in the target
  std::size_t scene;  // index in SceneSpec::spheres
};

// Silhouettes apart (with a margin) and inside the frame: a generated pose
// that fails is drawn again.
bool scene_is_clean(const sim::SceneSpec& s) {
  std::vector<sim::SphereTruth> truth;
  sim::SceneSpec probe = s;
  probe.noise = {};
  probe.blur_sigma_px = 0;
  sim::render_spheres_float(probe, &truth);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (!truth[i].imaged || !truth[i].fully_visible) return false;
    const auto& a = truth[i].ellipse_undistorted;
    if (a.cx < 80 || a.cy < 80 || a.cx > s.size.width - 80 || a.cy > s.size.height - 80) return false;
    for (std::size_t j = i + 1; j < truth.size(); ++j) {
      const auto& b = truth[j].ellipse_undistorted;
      if (std::hypot(a.cx - b.cx, a.cy - b.cy) < a.a + b.a + 25) return false;
    }
  }
  return true;
}

// The measured sphere at the truth's projected centre (within 3 px).
const SphereResult* measured_at(const Measurement& m, const sim::SphereTruth& t) {
  for (const auto& s : m.spheres)
    if (cv::norm(s.center_px - t.projected_center_px) < 3) return &s;
  return nullptr;
}

struct FrameCase {
  std::vector<std::size_t> targets;  // which targets are in view
  int missing = -1;                  // sphere of the first target not drawn
  bool reflection = false;
};

}  // namespace

TEST(TargetsRendered, IdsByGeometryInEveryFrame) {
  const std::vector<TargetSpec> targets{three_ball(), four_ball(), five_ball()};
  ASSERT_EQ(check_targets(targets), "");
  PipelineParams p;
  p.radius_mm = kRadius;
  p.targets = targets;
  Pipeline pipe(sim::paper_camera(), p);
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> about(0, 360), tilt(-60, 60), shift(-1, 1);
  const std::vector<FrameCase> cases{
      {{0}, -1, false},    {{1}, -1, false},   {{2}, -1, false},    // each alone
      {{1}, 2, false},     {{2}, 4, false},    {{2}, 0, false},     // a ball missing
      {{0}, -1, true},     {{1}, -1, true},    {{2}, 1, true},      // a reflection blob
      {{0, 1}, -1, false}, {{1, 2}, -1, true}, {{2, 0}, 3, false},  // two targets in one frame
  };
  int frames = 0, checked_spheres = 0, reflections_found = 0;
  for (int round = 0; round < 3; ++round) {
    for (const FrameCase& c : cases) {
      sim::SceneSpec scene;
      std::vector<Placed> placed;
      for (int attempt = 0;; ++attempt) {
        ASSERT_LT(attempt, 200) << "no clean pose found";
        scene = base_scene(static_cast<std::uint64_t>(1000 + frames));
        placed.clear();
        const bool two = c.targets.size() == 2;
        for (std::size_t ti = 0; ti < c.targets.size(); ++ti) {
          const TargetSpec& T = targets[c.targets[ti]];
          const cv::Matx33d R = sim::view_rotation(about(rng), tilt(rng), tilt(rng));
          const double x0 = two ? (ti == 0 ? -75 : 75) : 40 * shift(rng);
          const cv::Vec3d t = cv::Vec3d(x0, 25 * shift(rng), 480 + 40 * shift(rng)) - R * centroid(T);
          const auto spheres = sim::place_target(T.spheres_mm, R, t, kRadius);
          for (int k = 0; k < static_cast<int>(spheres.size()); ++k) {
            if (ti == 0 && k == c.missing) continue;
            placed.push_back({c.targets[ti], k, scene.spheres.size()});
            scene.spheres.push_back(spheres[static_cast<std::size_t>(k)]);
          }
        }
        if (scene_is_clean(scene)) break;
      }
      if (c.reflection) {
        // Two reflections near the top edge, bright as the spheres: an oval
        // smear (not a sphere's image: rejected, or measured as nonsense) and
        // a round one that measures as a valid sphere somewhere it is not.
        const double x = 300 + 1800 * (shift(rng) + 1) / 2;
        sim::add_reflection(scene, {x, 170}, 40, 26, 30, 200);
        sim::add_reflection(scene, {x + 140, 170}, 34, 34, 0, 200);
      }
      const auto r = sim::render_spheres(scene);
      pipe.reset_tracking();  // poses jump between frames: the geometry alone must identify
      const Measurement m = pipe.measure(frame_of(r.image, static_cast<std::uint64_t>(frames)));
      ASSERT_EQ(m.status, MeasureStatus::ok) << m.error;
      ASSERT_EQ(m.targets.size(), targets.size());
      for (const Placed& pl : placed) {
        const SphereResult* s = measured_at(m, r.truth[pl.scene]);
        ASSERT_NE(s, nullptr) << "frame " << frames << ": sphere not found";
        ASSERT_TRUE(s->valid) << "frame " << frames << ": " << s->reason;
        EXPECT_EQ(s->id, target_first_id(targets, pl.target) + pl.sphere) << "frame " << frames;
        EXPECT_EQ(s->target, static_cast<int>(pl.target)) << "frame " << frames;
        EXPECT_EQ(s->target_sphere, pl.sphere) << "frame " << frames;
        ++checked_spheres;
      }
      for (std::size_t t = 0; t < targets.size(); ++t) {
        const bool in_view = std::find(c.targets.begin(), c.targets.end(), t) != c.targets.end();
        const int expect =
            !in_view ? 0 : static_cast<int>(targets[t].spheres_mm.size()) - (t == c.targets[0] && c.missing >= 0);
        EXPECT_EQ(m.targets[t].spheres_matched, expect) << "frame " << frames << " target " << targets[t].name;
      }
      // Nothing else carries a target's id.
      for (const auto& s : m.spheres) {
        if (s.target < 0) {
          EXPECT_GE(s.id, total_target_spheres(targets)) << "frame " << frames;
        }
      }
      // The reflection was found as a blob (else this frame tests nothing
      // about it) and is on no target.
      if (c.reflection) {
        EXPECT_GT(m.spheres.size(), placed.size()) << "frame " << frames << ": the reflection was not found";
        reflections_found += m.spheres.size() > placed.size();
      }
      ++frames;
    }
  }
  EXPECT_EQ(frames, 36);
  std::printf("  %d frames, %d target spheres identified, %d reflection blobs found and left unmatched\n", frames,
              checked_spheres, reflections_found);
}

// Without targets: a three-ball target turning a full turn about the view
// axis in 10-degree steps keeps its ids (the rank by image column would swap
// them several times a turn).
TEST(TargetsRendered, IdsStayWithTheSpheresWhileATargetTurns) {
  const TargetSpec T = three_ball();
  PipelineParams p;
  p.radius_mm = kRadius;
  Pipeline pipe(sim::paper_camera(), p);
  std::vector<int> first;
  int swaps_by_column = 0;
  std::vector<int> last_rank;
  for (int f = 0; f <= 36; ++f) {
    sim::SceneSpec scene = base_scene(static_cast<std::uint64_t>(500 + f));
    const cv::Matx33d R = sim::view_rotation(10.0 * f, 20, -10);
    scene.spheres = sim::place_target(T.spheres_mm, R, cv::Vec3d(0, 0, 450) - R * centroid(T), kRadius);
    const auto r = sim::render_spheres(scene);
    const Measurement m = pipe.measure(frame_of(r.image, static_cast<std::uint64_t>(f)));
    ASSERT_EQ(m.spheres.size(), 3u) << "frame " << f;
    std::vector<int> ids;
    std::vector<double> u;
    for (const auto& t : r.truth) {
      const SphereResult* s = measured_at(m, t);
      ASSERT_NE(s, nullptr) << "frame " << f;
      ids.push_back(s->id);
      u.push_back(t.projected_center_px.x);
    }
    if (f == 0) first = ids;
    EXPECT_EQ(ids, first) << "frame " << f;
    std::vector<int> rank(3);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        rank[static_cast<std::size_t>(i)] += u[static_cast<std::size_t>(j)] < u[static_cast<std::size_t>(i)];
    if (!last_rank.empty() && rank != last_rank) ++swaps_by_column;
    last_rank = rank;
  }
  EXPECT_GE(swaps_by_column, 3);  // the old numbering would have changed this often
}

// The pose against the truth, normalised by the reported sigma: within 3
// sigma and honest (normalised error RMS 0.7-1.5 per parameter) over random
// poses of the three targets. Needs the per-sphere uncertainty of the
// measurement (issue #11): without it no sphere can take part in a pose and
// the test says so instead of passing.
TEST(TargetsRendered, PoseWithinThreeSigmaOfTruthAndSigmaHonest) {
  const std::vector<TargetSpec> targets{three_ball(), four_ball(), five_ball()};
  std::mt19937 rng(77);
  std::uniform_real_distribution<double> about(0, 360), tilt(-60, 60), shift(-1, 1);
  std::array<double, 6> z2{};
  std::array<double, 3> sz2{};
  double sa2 = 0, sc2 = 0, ns = 0, ss2 = 0;
  int n = 0, within = 0, values = 0;
  for (int f = 0; f < 30; ++f) {
    const std::size_t ti = static_cast<std::size_t>(f % 3);
    // The renderer places the spheres exactly at the nominal geometry: no
    // geometry uncertainty to add (the default 5 um would dominate the
    // transverse sigma of these spheres and make the pose look pessimistic).
    TargetSpec T = targets[ti];
    T.geometry_sigma_mm = 0;
    PipelineParams p;
    p.radius_mm = kRadius;
    p.targets = {T};
    Pipeline pipe(sim::paper_camera(), p);
    sim::SceneSpec scene;
    cv::Matx33d R;
    cv::Vec3d t;
    for (int attempt = 0;; ++attempt) {
      ASSERT_LT(attempt, 200);
      scene = base_scene(static_cast<std::uint64_t>(7000 + f));
      R = sim::view_rotation(about(rng), tilt(rng), tilt(rng));
      t = cv::Vec3d(40 * shift(rng), 25 * shift(rng), 480 + 40 * shift(rng)) - R * centroid(T);
      scene.spheres = sim::place_target(T.spheres_mm, R, t, kRadius);
      if (scene_is_clean(scene)) break;
    }
    const auto r = sim::render_spheres(scene);
    const Measurement m = pipe.measure(frame_of(r.image, static_cast<std::uint64_t>(f)));
    ASSERT_EQ(m.targets.size(), 1u);
    const TargetResult& tr = m.targets[0];
    if (!tr.valid && tr.reason.find("no uncertainty") != std::string::npos)
      GTEST_SKIP() << "the measurement reports no per-sphere sigma yet: " << tr.reason;
    ASSERT_TRUE(tr.valid) << "frame " << f << ": " << tr.reason;
    for (const auto& sp : m.spheres) {
      if (!sp.valid || sp.target_sphere < 0) continue;
      const cv::Vec3d e = sp.position_mm - r.truth[static_cast<std::size_t>(sp.target_sphere)].center_mm;
      const cv::Vec3d ray = sp.position_mm / cv::norm(sp.position_mm);
      // along the ray and across it
      const double along = e.dot(ray);
      const cv::Vec3d across = e - along * ray;
      for (int i = 0; i < 3; ++i) sz2[static_cast<std::size_t>(i)] += std::pow(e[i] / sp.sigma_mm[i], 2);
      sa2 += along * along, sc2 += across.dot(across) / 2, ns += 1;
      ss2 += sp.sigma_mm.dot(sp.sigma_mm);
    }
    if (tr.spheres_used < static_cast<int>(T.spheres_mm.size())) continue;  // an outlier call is its own test
    cv::Vec3d w;
    cv::Rodrigues(cv::Mat(tr.pose.rotation * R.t()), w);
    for (int i = 0; i < 6; ++i) {
      const double e = i < 3 ? w[i] : tr.pose.translation_mm[i - 3] - t[i - 3];
      const double z = e / std::sqrt(tr.pose.covariance(i, i));
      z2[static_cast<std::size_t>(i)] += z * z;
      within += std::abs(z) <= 3;
      ++values;
    }
    ++n;
  }
  std::printf(
      "  spheres: |error|/sigma_mm RMS x %.2f y %.2f z %.2f; RMS error along the ray %.4f, across %.4f mm; RMS "
      "sigma_3d %.4f\n",
      std::sqrt(sz2[0] / ns), std::sqrt(sz2[1] / ns), std::sqrt(sz2[2] / ns), std::sqrt(sa2 / ns), std::sqrt(sc2 / ns),
      std::sqrt(ss2 / ns));
  ASSERT_GE(n, 25);
  const char* names[6] = {"rot x", "rot y", "rot z", "x", "y", "z"};
  for (int i = 0; i < 6; ++i) {
    const double rms = std::sqrt(z2[static_cast<std::size_t>(i)] / n);
    std::printf("  %s: |error|/sigma RMS %.2f over %d poses\n", names[i], rms, n);
    EXPECT_GE(rms, 0.7) << names[i];
    EXPECT_LE(rms, 1.5) << names[i];
  }
  EXPECT_GE(within, static_cast<int>(0.97 * values)) << within << " of " << values << " within 3 sigma";
}
