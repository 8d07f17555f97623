sphered_add_test(test_config SOURCES test_config.cpp LABELS unit)
