# The status page against the real daemon on the sim backend: curl on every
# endpoint, the allow-list, headless Chromium, hostile clients, save_frames,
# Modbus requests and exceptions on /metrics from pymodbus, mbpoll and raw frames.
# /usr/bin/python3 scripts; exit code 77 = skipped (a tool is missing).
set(_cases endpoints allow_list refused_methods_and_paths browser hostile_clients save_frames_replay annotate_replay modbus_metrics
           prometheus_parser_self_test)
foreach(case IN LISTS _cases)
  add_test(NAME http.${case}
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_http.py
            --sphered $<TARGET_FILE:sphered> --source-dir ${PROJECT_SOURCE_DIR} ${case})
  set_tests_properties(http.${case} PROPERTIES LABELS "integration;http" TIMEOUT 180 SKIP_RETURN_CODE 77)
endforeach()
