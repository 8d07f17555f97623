# The application layer: the aggregate config (every key, every rule) and the replay.
sphered_add_test(test_config SOURCES test_config.cpp LAYERS app LABELS unit)
sphered_add_test(test_replay SOURCES test_replay.cpp LAYERS app sim LABELS unit)
# Real photographs (tests/data/real/): the shipped configs, the whole pipeline.
sphered_add_test(test_real_frames SOURCES test_real_frames.cpp LAYERS app LABELS unit)
