target_sources(sphered_core PRIVATE image_decode.cpp image_files.cpp jsonl.cpp replay.cpp)
