#pragma once
// The rigid targets the target tests use: three, four and five balls, none of
// whose geometries can be mistaken for another's (mm, target coordinates).
#include "targets/target_spec.hpp"

namespace sphered::test_support {

inline TargetSpec three_ball() {
  TargetSpec t;
  t.name = "three";
  t.spheres_mm = {{0, 0, 0}, {70, 0, 0}, {15, 48, 0}};
  return t;
}
inline TargetSpec four_ball() {
  TargetSpec t;
  t.name = "four";
  t.spheres_mm = {{0, 0, 0}, {83, 0, 0}, {20, 62, 0}, {50, 25, 40}};
  return t;
}
inline TargetSpec five_ball() {
  TargetSpec t;
  t.name = "five";
  t.spheres_mm = {{0, 0, 0}, {95, 0, 0}, {12, 74, 0}, {60, 47, 28}, {-30, 30, 50}};
  return t;
}

}  // namespace sphered::test_support
