#pragma once
// Shared test data for the calibration tests: the paper's camera, its board
// (11 x 8 squares of 10 mm = 10 x 7 inner corners) and a 30-view Zhang set
// rendered once into the build tree and reused by every test process (ctest
// runs each TEST in its own process; rendering and PNG writing dominate).
#include <string>
#include <vector>

#include "calib/calibrate.hpp"
#include "sphered/camera_model.hpp"
#include "sim/checkerboard.hpp"

namespace calibtest {

sphered::CameraModel paper_camera();  // fx 2303.012 ... k3 0.027, 2592 x 1944
sphered::sim::BoardGeometry paper_board();
sphered::calib::BoardSpec paper_spec();

// Blur sigma 1.0 px, noise sigma 2 grey levels, seeded per view.
sphered::sim::BoardSceneSpec paper_scene(const sphered::sim::BoardPose& pose, int index);

struct ViewFiles {
  std::string dir;  // view_00.png ... view_29.png
  std::vector<std::string> paths;
  std::vector<sphered::sim::BoardPose> poses;
};
constexpr int kViews = 30;
const ViewFiles& paper_views();

// A fresh, empty directory under the build tree for one test.
std::string scratch_dir(const std::string& name);
// Symlinks (or copies) of views [first, first + count) into dir.
void link_views(const ViewFiles& v, const std::string& dir, int first, int count);

}  // namespace calibtest
