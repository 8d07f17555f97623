target_sources(sphered_core PRIVATE experiments.cpp crb.cpp envelope.cpp)
