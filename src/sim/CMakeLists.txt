# The simulator's renderer: frames with exact ground truth (checking only).
sphered_add_layer(sim
  SOURCES renderer.cpp       # spheres and plain ellipses with exact ground truth
          checkerboard.cpp   # calibration boards at known poses
  DEPENDS common)
