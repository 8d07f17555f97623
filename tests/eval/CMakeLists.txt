sphered_add_test(test_accuracy SOURCES test_accuracy.cpp LABELS accuracy TIMEOUT 900)
# The same experiments on the baseline moment loop (CPUs without AVX2/FMA):
# float sums in another order must not cost accuracy.
gtest_discover_tests(test_accuracy DISCOVERY_MODE PRE_TEST TEST_SUFFIX .baseline_simd
  PROPERTIES TIMEOUT 900 LABELS accuracy ENVIRONMENT SPHERED_DISABLE_AVX2=1)
