sphered_add_test(test_jsonl SOURCES test_jsonl.cpp LABELS unit)
sphered_add_test(test_replay SOURCES test_replay.cpp LABELS unit)
