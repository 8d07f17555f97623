# The include graph obeys the declared layers; the link checks (one
# executable a layer, built with the tree) refuse upward calls.
add_test(NAME Layering.IncludesFollowTheLayers
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.py ${PROJECT_SOURCE_DIR})
set_tests_properties(Layering.IncludesFollowTheLayers PROPERTIES LABELS unit TIMEOUT 60
  PASS_REGULAR_EXPRESSION "layering clean")
add_test(NAME Layering.CheckerRefusesABackEdge
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.py --self-test ${PROJECT_SOURCE_DIR})
set_tests_properties(Layering.CheckerRefusesABackEdge PROPERTIES LABELS unit TIMEOUT 60
  PASS_REGULAR_EXPRESSION "a back-edge is refused")
