sphered_add_test(test_accuracy SOURCES test_accuracy.cpp LABELS accuracy TIMEOUT 900)
