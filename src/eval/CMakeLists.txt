# The paper's experiments on the simulator: accuracy-report and the accuracy tests.
sphered_add_layer(eval
  SOURCES experiments.cpp
  DEPENDS measure sim common)
