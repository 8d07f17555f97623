# Camera-to-robot registration: pose conventions against hand-computed cases,
# the solver on a simulated robot (fixed seeds), the registration: block.
sphered_add_test(test_robot_pose SOURCES test_robot_pose.cpp LAYERS registration LABELS unit)
sphered_add_test(test_registration_solver SOURCES test_solver.cpp sim_robot.cpp LAYERS registration LABELS unit TIMEOUT 300)
sphered_add_test(test_registration_config SOURCES test_registration_config.cpp sim_robot.cpp LAYERS registration LABELS unit)
