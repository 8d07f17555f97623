#pragma once
// accuracy-report --sweep N: the envelope drawn at random, every axis at once.
#include <cstdint>

namespace sphered::tools {

// Draws n conditions of issue #11's envelope at random (look, blur, contrast,
// noise, image radius, a saturated sphere, highlight with vignetting and a
// light gradient, a dust speck, an occluder; seeded by `seed`), renders one
// frame of each and prints a markdown table with the totals: what is found,
// valid, how honest the sigma is, and every sphere reported valid beyond 5
// sigma ("silently wrong"). Returns false when one was.
bool envelope_sweep(int n, std::uint64_t seed);

}  // namespace sphered::tools
