# Calibration: the board renderer, the calibration engine, the tool as a
# process, and the end-to-end check through the measurement pipeline.
# calib_views.cpp renders the shared 30-view set once into the build tree.
add_library(calib_test_views STATIC calib_views.cpp)
target_link_libraries(calib_test_views PUBLIC sphered::calib sphered::sim GTest::gtest PRIVATE sphered_warnings)
target_compile_definitions(calib_test_views PRIVATE SPHERED_BINARY_DIR="${PROJECT_BINARY_DIR}")
target_include_directories(calib_test_views PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

sphered_add_test(test_calibrate SOURCES test_calibrate.cpp LAYERS calib app LIBS calib_test_views LABELS unit TIMEOUT 300)

sphered_add_test(test_calibrate_tool SOURCES test_calibrate_tool.cpp LAYERS calib app LIBS calib_test_views LABELS integration TIMEOUT 300)
target_compile_definitions(test_calibrate_tool PRIVATE SPHERED_CALIBRATE_EXE="$<TARGET_FILE:sphered-calibrate>")
add_dependencies(test_calibrate_tool sphered-calibrate)

# End to end through the measurement pipeline and the sphere renderer (other
# areas): its own executable, so the tests above never depend on them.
sphered_add_test(test_calib_e2e SOURCES test_calib_e2e.cpp LAYERS calib app measure sim LIBS calib_test_views LABELS integration TIMEOUT 300)
