add_executable(accuracy-report main.cpp envelope_report.cpp gradmax.cpp sweep.cpp)
target_link_libraries(accuracy-report PRIVATE sphered::eval opencv_imgcodecs sphered_warnings)

# The sweep's first 30 draws of seed 1 (no sphere reported valid beyond 5
# sigma today): a black-box check of the tool and of those corners.
if(BUILD_TESTING)
  add_test(NAME AccuracyReport.SweepReportsNoSilentlyWrongSphere COMMAND accuracy-report --sweep 30 --sweep-seed 1)
  set_tests_properties(AccuracyReport.SweepReportsNoSilentlyWrongSphere PROPERTIES LABELS accuracy TIMEOUT 600)
endif()
