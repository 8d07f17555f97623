# Black-box tests of the sphered binary (sim / folder backends, a test
# NOTIFY_SOCKET, signals, exit codes) and of the shipped systemd files.
# /usr/bin/python3 scripts; exit code 77 = skipped.
set(_py /usr/bin/python3)
set(_daemon_cases
  version bad_arguments check_config_shipped check_config_bad startup_failure
  sigterm_clean_exit sigint_clean_exit watchdog_stops_when_frames_stop sim_measures_truth
  modbus_serves_results)
foreach(case IN LISTS _daemon_cases)
  add_test(NAME daemon.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_daemon.py
            --sphered $<TARGET_FILE:sphered> --source-dir ${PROJECT_SOURCE_DIR} ${case})
  set_tests_properties(daemon.${case} PROPERTIES LABELS "integration;daemon" TIMEOUT 60 SKIP_RETURN_CODE 77)
endforeach()

foreach(case verify security install)
  add_test(NAME systemd.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_systemd.py
            --sphered $<TARGET_FILE:sphered> --source-dir ${PROJECT_SOURCE_DIR}
            --build-dir ${PROJECT_BINARY_DIR} ${case})
  set_tests_properties(systemd.${case} PROPERTIES LABELS "integration;systemd" TIMEOUT 120 SKIP_RETURN_CODE 77)
endforeach()

# Operating it: reload (SIGHUP), SIGUSR1, journald priorities, the JSON Lines
# contract (docs/jsonl.schema.json, seq, rotation, UTF-8), --register-map.
foreach(case reload reload_modbus_allow modbus_connect_log_limited jsonl_schema_seq_rotation restart_appends_seq replay_schema_non_utf8 journald_priorities
             register_map_export)
  add_test(NAME operate.${case}
    COMMAND ${_py} ${CMAKE_CURRENT_SOURCE_DIR}/test_operate.py
            --sphered $<TARGET_FILE:sphered> --source-dir ${PROJECT_SOURCE_DIR} ${case})
  set_tests_properties(operate.${case} PROPERTIES LABELS "integration;daemon" TIMEOUT 90 SKIP_RETURN_CODE 77)
endforeach()
