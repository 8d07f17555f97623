# Zhang calibration around OpenCV (sphered-calibrate and its tests).
sphered_add_layer(calib
  SOURCES calibrate.cpp
  DEPENDS io common
  PUBLIC_LIBS opencv_calib3d opencv_imgcodecs)
