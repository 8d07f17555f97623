# The fake GigE Vision camera: a library (shared with the Aravis backend tests)
# and the standalone sphered-fake-camera program.
if(NOT SPHERED_WITH_ARAVIS)
  return()
endif()

add_library(sphered_fake_gige STATIC fake_gige_camera.cpp)
target_include_directories(sphered_fake_gige PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sphered_fake_gige
  PUBLIC sphered::sim sphered::common
  PRIVATE PkgConfig::ARAVIS sphered_warnings)

add_executable(sphered-fake-camera main.cpp)
target_link_libraries(sphered-fake-camera PRIVATE sphered_fake_gige sphered::app opencv_imgcodecs PkgConfig::ARAVIS sphered_warnings)
# A test tool: installed by a plain `cmake --install`, not part of the package.
install(TARGETS sphered-fake-camera RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT devtools)
