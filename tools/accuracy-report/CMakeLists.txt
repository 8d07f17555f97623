add_executable(accuracy-report main.cpp envelope_report.cpp gradmax.cpp)
target_link_libraries(accuracy-report PRIVATE sphered::eval opencv_imgcodecs sphered_warnings)
