# The corpus replay runs in the normal suite with any compiler.
sphered_add_test(test_fuzz_corpus SOURCES test_fuzz_corpus.cpp modbus_frame_harness.cpp config_harness.cpp
  LAYERS modbus app LABELS fuzz modbus config TIMEOUT 120)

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

# With fuzzers switched on, a short bounded run over the corpus is a test, with
# a fixed seed: CI must fail on the change, not on the random draw (seed 1802583247
# found the yaml-cpp hang in CI that ten local runs had not; see docs/testing.md).
if(SPHERED_BUILD_FUZZERS AND DEFINED _fuzz_exe)
  # New inputs go to the first folder (in the build tree), never into the
  # source corpus; add them there by hand with -merge=1 when they matter.
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_new_inputs)
  add_test(NAME fuzz_modbus_frames_smoke
    COMMAND ${_fuzz_exe} -seed=1 -runs=20000 -max_len=1100 -timeout=10
            ${CMAKE_CURRENT_BINARY_DIR}/fuzz_new_inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/modbus_frames)
  set_tests_properties(fuzz_modbus_frames_smoke PROPERTIES LABELS "fuzz;modbus" TIMEOUT 300)
endif()


# The config loader's libFuzzer target (fuzz_config.cpp over config_harness.cpp):
# parse_config() and the ConfigSection rules carry the fuzzer's instrumentation
# (app/config.cpp and the common layer, compiled by clang here); the per-layer
# key parsers it calls (capture, measure, registration, io, modbus, http) come from the
# layer libraries the project's compiler built, linked as they are (same
# libstdc++), so they are exercised without coverage feedback.
set(_fuzz_cfg_src
  ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_config.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/config_harness.cpp
  ${PROJECT_SOURCE_DIR}/src/app/config.cpp
  $<TARGET_PROPERTY:sphered_common,SOURCES>)
set(_fuzz_cfg_layers capture sim measure targets registration io modbus http annotate state)
set(_fuzz_cfg_archives)
foreach(l IN LISTS _fuzz_cfg_layers)
  if(TARGET sphered_${l})
    list(APPEND _fuzz_cfg_archives $<TARGET_FILE:sphered_${l}>)
  endif()
endforeach()
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_config ${_fuzz_cfg_src})
  if(NOT SPHERED_BUILD_FUZZERS)
    set_target_properties(fuzz_config PROPERTIES EXCLUDE_FROM_ALL ON)
  endif()
  target_compile_options(fuzz_config PRIVATE ${_fuzz_flags})
  target_link_options(fuzz_config PRIVATE ${_fuzz_flags})
  target_include_directories(fuzz_config PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_BINARY_DIR}/include ${PROJECT_SOURCE_DIR}/src)
  foreach(l IN LISTS _fuzz_cfg_layers)
    if(TARGET sphered_${l})
      target_link_libraries(fuzz_config PRIVATE sphered_${l})
    endif()
  endforeach()
  set(_fuzz_cfg_exe $<TARGET_FILE:fuzz_config>)
elseif(SPHERED_CLANGXX)
  pkg_check_modules(_FUZZ_CFG_DEPS QUIET aravis-0.8 libpng cpp-httplib)
  set(_fuzz_cfg_exe ${CMAKE_CURRENT_BINARY_DIR}/libfuzzer/fuzz_config)
  set(_fuzz_cfg_deps)
  foreach(l IN LISTS _fuzz_cfg_layers)
    if(TARGET sphered_${l})
      list(APPEND _fuzz_cfg_deps sphered_${l})
    endif()
  endforeach()
  add_custom_command(OUTPUT ${_fuzz_cfg_exe}
    COMMAND ${SPHERED_CLANGXX} -std=c++20 ${_fuzz_flags} ${_FUZZ_DEPS_CFLAGS}
            -I${PROJECT_SOURCE_DIR}/include -I${PROJECT_BINARY_DIR}/include -I${PROJECT_SOURCE_DIR}/src
            ${_fuzz_cfg_src} -o ${_fuzz_cfg_exe}
            -Wl,--start-group ${_fuzz_cfg_archives} -Wl,--end-group
            ${_FUZZ_CFG_DEPS_LDFLAGS} ${_fuzz_libs}
    DEPENDS ${_fuzz_cfg_src} ${_fuzz_cfg_deps} ${PROJECT_BINARY_DIR}/include/sphered/version.hpp
    COMMENT "Building libFuzzer target fuzz_config with ${SPHERED_CLANGXX}"
    COMMAND_EXPAND_LISTS VERBATIM)
  add_custom_target(fuzz_config ${_fuzz_all} DEPENDS ${_fuzz_cfg_exe})
endif()

# A short bounded run over the config corpus, like the Modbus one. Configs are
# at most 64 KiB; 4 KiB inputs reach every rule and keep the run short.
if(SPHERED_BUILD_FUZZERS AND DEFINED _fuzz_cfg_exe)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_config_new_inputs)
  add_test(NAME fuzz_config_smoke
    COMMAND ${_fuzz_cfg_exe} -seed=1 -runs=5000 -max_len=4096 -timeout=10 -rss_limit_mb=2048
            ${CMAKE_CURRENT_BINARY_DIR}/fuzz_config_new_inputs ${CMAKE_CURRENT_SOURCE_DIR}/corpus/config)
  set_tests_properties(fuzz_config_smoke PROPERTIES LABELS "fuzz;config" TIMEOUT 300)
endif()
