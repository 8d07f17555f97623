sphered_add_test(test_annotate SOURCES test_annotate.cpp LAYERS annotate LABELS unit)
