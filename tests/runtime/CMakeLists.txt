sphered_add_test(test_runtime
  SOURCES test_frame_slot.cpp test_stats.cpp test_runtime.cpp
  LABELS unit TIMEOUT 60)
