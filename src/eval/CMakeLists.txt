# The paper's experiments and the envelope of issue #11 on the simulator:
# accuracy-report and the accuracy tests.
sphered_add_layer(eval
  SOURCES experiments.cpp
          crb.cpp        # Cramer-Rao bound of an edge profile / sphere image
          envelope.cpp   # the envelope conditions, scored with sigma and bound
  DEPENDS measure sim common)
