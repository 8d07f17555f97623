sphered_add_test(test_accuracy SOURCES test_accuracy.cpp LAYERS eval LABELS accuracy TIMEOUT 900)
sphered_add_test(test_envelope SOURCES test_envelope.cpp LAYERS eval LABELS accuracy TIMEOUT 300)
# The same experiments on the baseline moment loop (CPUs without AVX2/FMA):
# float sums in another order must not cost accuracy.
gtest_discover_tests(test_accuracy DISCOVERY_MODE PRE_TEST TEST_SUFFIX .baseline_simd
  PROPERTIES TIMEOUT 900 LABELS accuracy ENVIRONMENT SPHERED_DISABLE_AVX2=1)

# The documented bound tool runs and covers the three ranges of the report.
add_test(NAME Tools.ProfileCrbPrintsTheBound
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/accuracy-report/profile_crb.py)
set_tests_properties(Tools.ProfileCrbPrintsTheBound PROPERTIES LABELS accuracy TIMEOUT 120
  PASS_REGULAR_EXPRESSION "\\| 250 \\| 129 \\|.*\\| 400 \\| 81 \\|.*\\| 600 \\| 54 \\| 21.5 / 13.3 \\| 0.003")
