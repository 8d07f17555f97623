# The tree is written in one style (.clang-format), checked, not hoped for.
add_test(NAME Format.TreeObeysClangFormat
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_format.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(Format.TreeObeysClangFormat PROPERTIES LABELS unit TIMEOUT 120
  PASS_REGULAR_EXPRESSION "format clean")
add_test(NAME Format.CheckerRefusesAMisformattedFile
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_format.sh ${PROJECT_SOURCE_DIR} --self-test)
set_tests_properties(Format.CheckerRefusesAMisformattedFile PROPERTIES LABELS unit TIMEOUT 60
  PASS_REGULAR_EXPRESSION "a misformatted file is refused")
