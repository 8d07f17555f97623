# The Modbus interface of the real daemon, read by independent clients:
# pymodbus (Debian python3-pymodbus 3.0), mbpoll and a libmodbus program.
add_executable(modbus_read_block modbus_read_block.cpp)
target_link_libraries(modbus_read_block PRIVATE PkgConfig::MODBUS sphered_warnings)

if(TARGET sphered)
  foreach(case ABCD CDAB hostile)
    add_test(NAME modbus.real_clients_${case}
      COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_modbus_clients.py
              --sphered $<TARGET_FILE:sphered> --source-dir ${PROJECT_SOURCE_DIR}
              --libmodbus-client $<TARGET_FILE:modbus_read_block> ${case})
    set_tests_properties(modbus.real_clients_${case} PROPERTIES
      LABELS "integration;modbus" TIMEOUT 180 SKIP_RETURN_CODE 77 RUN_SERIAL ON)
  endforeach()
endif()

# Live registration capture (issue #12): pymodbus plays the robot.
if(TARGET sphered AND TARGET sphered-register)
  add_test(NAME modbus.robot_capture
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_robot_capture.py
            --sphered $<TARGET_FILE:sphered> --source-dir ${PROJECT_SOURCE_DIR}
            --register $<TARGET_FILE:sphered-register> capture)
  set_tests_properties(modbus.robot_capture PROPERTIES LABELS "integration;modbus" TIMEOUT 180 RUN_SERIAL ON)
endif()
