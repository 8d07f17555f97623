find_package(GTest REQUIRED)
include(GoogleTest)

# sphered_add_test(<name> SOURCES ... [LIBS ...] [LABELS ...] [TIMEOUT s])
# One gtest executable linked to the core; each TEST() becomes a ctest entry.
function(sphered_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  add_executable(${name} ${T_SOURCES})
  # Tests write and read images with OpenCV's imgcodecs (the daemon does not
  # link it) and the calibration tests use sphered::calib.
  target_link_libraries(${name} PRIVATE sphered::calib ${SPHERED_IMGCODECS} sphered::core GTest::gtest GTest::gmock
                        GTest::gtest_main sphered_warnings ${T_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR})  # support/ helpers
  target_compile_definitions(${name} PRIVATE
    SPHERED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPHERED_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()

# One folder per area, mirroring src/.
foreach(area config measure sim io eval capture runtime modbus calib integration fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
