sphered_add_test(test_http_units SOURCES test_http_units.cpp LAYERS http LABELS unit)
