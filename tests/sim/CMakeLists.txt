sphered_add_test(test_renderer SOURCES test_renderer.cpp LABELS unit sim)
