sphered_add_test(test_targets SOURCES test_targets.cpp LAYERS targets LABELS unit)
