# Each tool lives in its own folder with its own CMakeLists.txt.
foreach(tool sphered-calibrate sphered-register sphered-fake-camera accuracy-report)
  if(tool STREQUAL "accuracy-report" AND NOT SPHERED_BUILD_ACCURACY)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${tool}/CMakeLists.txt)
    add_subdirectory(${tool})
  endif()
endforeach()
