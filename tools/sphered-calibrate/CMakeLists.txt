# sphered-calibrate: Zhang calibration from checkerboard images. The logic is
# in the core (sphered/calib/calibrate.hpp) so tests call it directly.
add_executable(sphered-calibrate main.cpp)
target_link_libraries(sphered-calibrate PRIVATE sphered::calib sphered_warnings)
install(TARGETS sphered-calibrate RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
