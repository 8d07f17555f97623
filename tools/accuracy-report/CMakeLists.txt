add_executable(accuracy-report main.cpp)
target_link_libraries(accuracy-report PRIVATE sphered::core ${SPHERED_IMGCODECS} sphered_warnings)
