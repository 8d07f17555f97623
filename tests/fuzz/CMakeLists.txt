# The corpus replay runs in the normal suite with any compiler.
sphered_add_test(test_fuzz_corpus SOURCES test_fuzz_corpus.cpp modbus_frame_harness.cpp LAYERS modbus LABELS fuzz modbus TIMEOUT 120)

# The libFuzzer target needs clang. With clang as the project compiler it is a
# normal target; otherwise, if clang++ is installed, it is built by invoking
# clang++ directly on the Modbus sources (so that they carry the fuzzer's
# coverage instrumentation). It is part of `all` only with SPHERED_BUILD_FUZZERS=ON.
# The harness plus every source of the layers it exercises, taken from the
# layer targets themselves (never a hand-kept list that drifts).
set(_fuzz_src
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_modbus_frames.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/modbus_frame_harness.cpp
  $<TARGET_PROPERTY:sphered_modbus,SOURCES>
  $<TARGET_PROPERTY:sphered_state,SOURCES>
  $<TARGET_PROPERTY:sphered_common,SOURCES>)
set(_fuzz_libs -lspdlog -lfmt -lopencv_core -lopencv_imgproc -lopencv_calib3d -lyaml-cpp -lpthread)
set(_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1 -Wall -Wextra)
if(SPHERED_WERROR)
  list(APPEND _fuzz_flags -Werror)  # the fuzzer's clang, like the project's compiler
endif()
if(SPHERED_BUILD_FUZZERS)
  set(_fuzz_all ALL)
else()
  set(_fuzz_all)
endif()

if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_modbus_frames ${_fuzz_src})
  if(NOT SPHERED_BUILD_FUZZERS)
    set_target_properties(fuzz_modbus_frames PROPERTIES EXCLUDE_FROM_ALL ON)
  endif()
  target_compile_options(fuzz_modbus_frames PRIVATE ${_fuzz_flags})
  target_link_options(fuzz_modbus_frames PRIVATE ${_fuzz_flags})
  target_include_directories(fuzz_modbus_frames PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_BINARY_DIR}/include ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(fuzz_modbus_frames PRIVATE opencv_core opencv_imgproc opencv_calib3d Eigen3::Eigen spdlog::spdlog yaml-cpp Threads::Threads)
  set(_fuzz_exe $<TARGET_FILE:fuzz_modbus_frames>)
else()
  find_program(SPHERED_CLANGXX NAMES clang++ clang++-14)
  if(SPHERED_CLANGXX)
    find_package(PkgConfig REQUIRED)
    pkg_check_modules(_FUZZ_DEPS QUIET spdlog opencv4 yaml-cpp eigen3)
    set(_fuzz_exe ${CMAKE_CURRENT_BINARY_DIR}/libfuzzer/fuzz_modbus_frames)
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/libfuzzer)
    add_custom_command(OUTPUT ${_fuzz_exe}
      COMMAND ${SPHERED_CLANGXX} -std=c++20 ${_fuzz_flags} ${_FUZZ_DEPS_CFLAGS}
              -I${PROJECT_SOURCE_DIR}/include -I${PROJECT_BINARY_DIR}/include -I${PROJECT_SOURCE_DIR}/src
              ${_fuzz_src} -o ${_fuzz_exe} ${_fuzz_libs}
      DEPENDS ${_fuzz_src} ${PROJECT_BINARY_DIR}/include/sphered/version.hpp
      COMMENT "Building libFuzzer target fuzz_modbus_frames with ${SPHERED_CLANGXX}"
      COMMAND_EXPAND_LISTS VERBATIM)
    add_custom_target(fuzz_modbus_frames ${_fuzz_all} DEPENDS ${_fuzz_exe})
  endif()
endif()

# With fuzzers switched on, a short bounded run over the corpus is a test.
if(SPHERED_BUILD_FUZZERS AND DEFINED _fuzz_exe)
  # New inputs go to the first folder (in the build tree), never into the
  # source corpus; add them there by hand with -merge=1 when they matter.
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_new_inputs)
  add_test(NAME fuzz_modbus_frames_smoke
    COMMAND ${_fuzz_exe} -runs=20000 -max_len=1100 -timeout=10
            ${CMAKE_CURRENT_BINARY_DIR}/fuzz_new_inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/modbus_frames)
  set_tests_properties(fuzz_modbus_frames_smoke PROPERTIES LABELS "fuzz;modbus" TIMEOUT 300)
endif()
