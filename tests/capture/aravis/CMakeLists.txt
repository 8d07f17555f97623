# Aravis backend tests. The unit tests are pure; the GigE tests run Aravis'
# fake GigE Vision camera in-process on 127.0.0.1, whose GVCP port (UDP 3956)
# is fixed: they hold the ctest resource lock "gige_fake_camera" so no two
# run at once (in this or any other test binary that takes the same lock).
sphered_add_test(test_aravis_units
  SOURCES test_aravis_units.cpp
  LAYERS capture
  LIBS PkgConfig::ARAVIS
  LABELS unit)
target_include_directories(test_aravis_units PRIVATE ${PROJECT_SOURCE_DIR}/src/capture/aravis)

# Not sphered_add_test: it has no way to pass RESOURCE_LOCK to the discovered tests.
add_executable(test_aravis_gige test_aravis_gige.cpp)
target_link_libraries(test_aravis_gige PRIVATE
  sphered::capture sphered::app sphered_fake_gige GTest::gtest GTest::gtest_main sphered_warnings)
target_compile_definitions(test_aravis_gige PRIVATE
  SPHERED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPHERED_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(test_aravis_gige DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 120 LABELS integration RESOURCE_LOCK gige_fake_camera
  # RUN_SERIAL: 5 MP frames over loopback lose packets when the other core is
  # busy with a parallel test; the measurement assertions need whole frames.
  RUN_SERIAL TRUE)
