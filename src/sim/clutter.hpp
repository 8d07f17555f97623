#pragma once
// Cluttered-cell scenery for the renderer's SceneBackdrop (issue #16): what a
// real cell puts around a sphere, as used by the detection tests
// (tests/measure/test_detection.cpp) and the envelope rows of accuracy-report
// (src/eval/envelope.cpp). Pure functions of their arguments and seed.
#include <cstdint>

#include <opencv2/core.hpp>

#include "sim/renderer.hpp"

namespace sphered::sim {

// A brick wall above a bright tiled floor: rows of 60 x 24 px bricks of random
// grey 45-95 (fixed by `seed`) with dark mortar (40), the floor (185, with
// darker joints running to the bottom) from row floor_y down; blurred by 1 px.
// CV_8UC1 of `size`.
cv::Mat hall_backdrop(cv::Size size, int floor_y, std::uint64_t seed);

// The sphere's support in front of it: a dark seat (grey `level`) across the
// lowest 8 % of the silhouette's diameter and a post below, for a silhouette
// at `centre` (distorted px) with image radius `rho` px. It becomes the
// scene's occluder layer (std::invalid_argument if the scene has one).
void add_support(SceneSpec& scene, cv::Point2d centre, double rho, double level = 25);

}  // namespace sphered::sim
