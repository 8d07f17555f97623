sphered_add_test(test_jsonl SOURCES test_jsonl.cpp LAYERS io LIBS nlohmann_json::nlohmann_json LABELS unit)
sphered_add_test(test_image_encode SOURCES test_image_encode.cpp LAYERS io LABELS unit)
