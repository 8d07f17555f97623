add_executable(accuracy-report main.cpp envelope_report.cpp gradmax.cpp)
target_link_libraries(accuracy-report PRIVATE sphered::core sphered_warnings)
