sphered_add_test(test_runtime_units SOURCES test_frame_slot.cpp test_stats.cpp LAYERS runtime LABELS unit TIMEOUT 60)
# The runtime with real parts: the sim and folder sources and the real Pipeline,
# wired as the application wires them.
sphered_add_test(test_runtime SOURCES test_runtime.cpp LAYERS app sim LABELS unit TIMEOUT 60)
