cmake_minimum_required(VERSION 3.25)
project(sphered VERSION 0.1.0 DESCRIPTION "Sphere-target measurement daemon" LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

include(CTest)              # defines BUILD_TESTING (ON by default)
include(FeatureSummary)
include(GNUInstallDirs)

option(SPHERED_WITH_ARAVIS "Build the Aravis (GigE Vision / USB3 Vision) capture backend" ON)
option(SPHERED_WITH_V4L2   "Build the V4L2 capture backend" ON)
option(SPHERED_WITH_SYSTEMD "Link libsystemd for sd_notify / watchdog" ON)
option(SPHERED_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
option(SPHERED_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
option(SPHERED_BUILD_ACCURACY "Build the accuracy experiments (tests/eval, tools/accuracy-report)" ON)
option(SPHERED_SANITIZE "Build everything with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(SPHERED_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)

find_package(PkgConfig REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
# The daemon links no opencv_imgcodecs (GDAL, poppler, MariaDB, curl, ... behind it):
# frames are decoded with libpng and a PNM parser (src/io/image_decode.cpp).
# Only calib (sphered-calibrate), the tools and the tests use imgcodecs.
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)  # the status page's JPEGs (io/image_encode.hpp), without imgcodecs
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(Threads REQUIRED)
# The status page (src/http/): Debian builds cpp-httplib as a shared library;
# nlohmann's JSON writes /status.json.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json 3 REQUIRED)
# libmodbus is an independent client for the tests and benchmarks; the daemon
# does not link it (its server speaks the protocol itself).
if(BUILD_TESTING OR SPHERED_BUILD_BENCHMARKS)
  pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET libmodbus)
endif()
set_package_properties(OpenCV PROPERTIES TYPE REQUIRED PURPOSE "image I/O, undistortion, calibration")
set_package_properties(Eigen3 PROPERTIES TYPE REQUIRED PURPOSE "conic fit and sphere geometry solvers")

if(SPHERED_WITH_ARAVIS)
  pkg_check_modules(ARAVIS IMPORTED_TARGET aravis-0.8)
  if(NOT ARAVIS_FOUND)
    message(WARNING "aravis-0.8 not found (install libaravis-dev and libusb-1.0-0-dev): Aravis backend disabled")
    set(SPHERED_WITH_ARAVIS OFF)
  endif()
endif()
if(SPHERED_WITH_SYSTEMD)
  pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
  if(NOT SYSTEMD_FOUND)
    message(WARNING "libsystemd not found: sd_notify disabled")
    set(SPHERED_WITH_SYSTEMD OFF)
  endif()
endif()
add_feature_info(aravis SPHERED_WITH_ARAVIS "GigE Vision / USB3 Vision backend")
add_feature_info(v4l2 SPHERED_WITH_V4L2 "V4L2 backend")
add_feature_info(systemd SPHERED_WITH_SYSTEMD "sd_notify READY/WATCHDOG/STATUS")
add_feature_info(benchmarks SPHERED_BUILD_BENCHMARKS "Google Benchmark targets")
add_feature_info(fuzzers SPHERED_BUILD_FUZZERS "libFuzzer targets")
add_feature_info(accuracy SPHERED_BUILD_ACCURACY "accuracy experiments: tests/eval and tools/accuracy-report")
add_feature_info(sanitize SPHERED_SANITIZE "AddressSanitizer + UndefinedBehaviorSanitizer build")
add_feature_info(werror SPHERED_WERROR "warnings are errors")

if(SPHERED_SANITIZE)
  # Everything of ours (libraries, tools, tests) carries the sanitizers; the
  # first report aborts the test that triggered it.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/SpheredWarnings.cmake)
include(cmake/SpheredLayers.cmake)

add_subdirectory(src)
add_subdirectory(tools)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
if(SPHERED_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

include(cmake/Install.cmake)   # config, systemd unit, sysusers, tmpfiles, sysctl and udev files, man pages, docs
include(cmake/Package.cmake)   # the Debian package (cpack -G DEB)

feature_summary(WHAT ALL)
