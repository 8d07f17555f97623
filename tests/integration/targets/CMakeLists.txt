# The sphered binary with targets: configured (issue #12): bad target
# configurations and bad --teach-target arguments exit 2 naming the problem.
set(_py /usr/bin/python3)
foreach(case too_few_spheres duplicate_geometries teach_arguments daemon_identifies_target)
  add_test(NAME targets.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_targets_cli.py --sphered $<TARGET_FILE:sphered>
            --source-dir ${PROJECT_SOURCE_DIR} ${case})
  set_tests_properties(targets.${case} PROPERTIES LABELS "integration" TIMEOUT 60)
endforeach()

# Target poses in the robot base frame (registration:), over JSON Lines and
# Modbus (pymodbus), against the simulator's truth; a changed targets: /
# registration: applied by SIGHUP.
foreach(case base_frame_pose reload_applies_targets)
  add_test(NAME targets.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_targets_base.py --sphered $<TARGET_FILE:sphered>
            --source-dir ${PROJECT_SOURCE_DIR} ${case})
  set_tests_properties(targets.${case} PROPERTIES LABELS "integration" TIMEOUT 120 SKIP_RETURN_CODE 77)
endforeach()
