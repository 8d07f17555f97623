find_package(GTest REQUIRED)
find_package(nlohmann_json 3 REQUIRED)  # tests parse JSON output instead of searching substrings
include(GoogleTest)

# sphered_add_test(<name> SOURCES ... LAYERS <layer>... [LIBS ...] [LABELS ...] [TIMEOUT s])
# One gtest executable linked to the layers it tests (and what they need
# themselves, transitively); each TEST() becomes a ctest entry.
function(sphered_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LAYERS;LIBS;LABELS" ${ARGN})
  if(NOT T_LAYERS)
    message(FATAL_ERROR "sphered_add_test(${name}): name the LAYERS it tests")
  endif()
  list(TRANSFORM T_LAYERS PREPEND sphered::)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  add_executable(${name} ${T_SOURCES})
  # Tests write images with OpenCV's imgcodecs, which the daemon's layers do not link.
  target_link_libraries(${name} PRIVATE ${T_LAYERS} opencv_imgcodecs GTest::gtest GTest::gmock GTest::gtest_main
                        sphered_warnings ${T_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_FUNCTION_LIST_DIR})  # support/ helpers
  target_compile_definitions(${name} PRIVATE
    SPHERED_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SPHERED_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}")
endfunction()

# One folder per layer, mirroring src/; then the black-box and fuzz tests.
foreach(area common io targets measure sim registration annotate capture state modbus http runtime app eval calib integration fuzz layering format package)
  if(area STREQUAL "eval" AND NOT SPHERED_BUILD_ACCURACY)
    continue()  # the sanitizer tree: these test numbers, not memory, and take the longest to build and run
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
