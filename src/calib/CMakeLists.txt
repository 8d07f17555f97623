target_sources(sphered_core PRIVATE calibrate.cpp)  # Zhang calibration around OpenCV (sphered-calibrate)
