# Drawing what the measurement saw: one module for the replay's --annotate,
# the live status page and the tests.
sphered_add_layer(annotate
  SOURCES annotate.cpp
  DEPENDS common)
