# Sources of this area are added here with target_sources(sphered_core PRIVATE ...).
