target_sources(sphered_core PRIVATE
  renderer.cpp     # spheres and plain ellipses with exact ground truth
  checkerboard.cpp)  # calibration boards at known poses
