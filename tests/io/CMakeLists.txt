sphered_add_test(test_jsonl SOURCES test_jsonl.cpp LABELS unit)
