# The core library: everything the daemon, the tools and the tests share.
# Each area's folder adds its own sources with target_sources(), so areas can
# grow independently; backends that need optional packages guard themselves.
add_library(sphered_core STATIC)
add_library(sphered::core ALIAS sphered_core)
target_include_directories(sphered_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
target_link_libraries(sphered_core
  PUBLIC  ${SPHERED_OPENCV_CORE_LIBS} Eigen3::Eigen spdlog::spdlog Threads::Threads
  PUBLIC  yaml-cpp
  PRIVATE PkgConfig::MODBUS PNG::PNG sphered_warnings)

configure_file(${PROJECT_SOURCE_DIR}/include/sphered/version.hpp.in
               ${PROJECT_BINARY_DIR}/include/sphered/version.hpp @ONLY)

add_subdirectory(common)
add_subdirectory(config)
add_subdirectory(measure)
add_subdirectory(sim)
add_subdirectory(calib)
add_subdirectory(io)
add_subdirectory(capture)
add_subdirectory(runtime)
add_subdirectory(modbus)
add_subdirectory(eval)

# The daemon: main.cpp only parses arguments and hands over to the core.
add_executable(sphered main.cpp)
target_link_libraries(sphered PRIVATE sphered::core sphered_warnings)
install(TARGETS sphered RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
