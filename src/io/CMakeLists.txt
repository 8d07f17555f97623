target_sources(sphered_core PRIVATE jsonl.cpp replay.cpp)
