sphered_add_test(test_renderer SOURCES test_renderer.cpp LAYERS sim LABELS unit sim)
# The board renderer, checked through OpenCV's corner finder and calibration.
sphered_add_test(test_checkerboard SOURCES test_checkerboard.cpp LAYERS sim calib LIBS calib_test_views
  LABELS unit TIMEOUT 120)
