# Camera-to-robot registration: pose conventions against hand-computed cases,
# the solver on a simulated robot (fixed seeds), the registration: block.
sphered_add_test(test_robot_pose SOURCES test_robot_pose.cpp LAYERS registration LABELS unit)
sphered_add_test(test_registration_solver SOURCES test_solver.cpp sim_robot.cpp LAYERS registration LABELS unit TIMEOUT 300)
sphered_add_test(test_registration_config SOURCES test_registration_config.cpp sim_robot.cpp LAYERS registration LABELS unit)

# The tool as a process (exit codes, output, the block it writes), and end to
# end from rendered frames through the pipeline (--frames).
sphered_add_test(test_register_tool SOURCES test_register_tool.cpp sim_robot.cpp LAYERS registration app sim
                 LABELS integration TIMEOUT 600)
target_compile_definitions(test_register_tool PRIVATE SPHERED_REGISTER_EXE="$<TARGET_FILE:sphered-register>")
add_dependencies(test_register_tool sphered-register)
