# Camera-to-robot-base registration (issue #12): robot pose conventions, the
# joint solver, the daemon's registration: block. Tools (sphered-register),
# the app layer and tests use it.
sphered_add_layer(registration
  SOURCES robot_pose.cpp solver.cpp registration_config.cpp
  DEPENDS common)
