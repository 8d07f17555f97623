# Zhang calibration around OpenCV (sphered-calibrate and its tests). Its own
# library because it reads images with OpenCV's imgcodecs, which the daemon
# does not link (see SPHERED_IMGCODECS in the top-level CMakeLists.txt).
add_library(sphered_calib STATIC calibrate.cpp)
add_library(sphered::calib ALIAS sphered_calib)
target_link_libraries(sphered_calib PUBLIC sphered::core ${SPHERED_IMGCODECS} PRIVATE sphered_warnings)
