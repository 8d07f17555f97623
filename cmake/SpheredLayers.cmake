# sphered_add_layer(<layer> SOURCES ... [DEPENDS <layer>...] [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
#
# One static library per layer (docs/architecture.md), linked strictly downward:
# DEPENDS names the layers below that this one may use. A layer that calls
# into a layer it does not name fails to link: every layer also gets a
# link-check executable (sphered_linkcheck_<layer>) that pulls in every object
# of the layer with --whole-archive and links only what DEPENDS names, so an
# upward call is an undefined reference at build time, not a review comment.
# tests/layering checks the #include lines against the same graph.
#
# Headers live beside their sources and are included by layer path
# ("measure/pipeline.hpp"); include/sphered/ holds only the contracts several
# layers share.
set_property(GLOBAL PROPERTY SPHERED_LAYERS "")

function(sphered_add_layer layer)
  cmake_parse_arguments(L "" "" "SOURCES;DEPENDS;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  set(target sphered_${layer})
  list(TRANSFORM L_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/ REGEX "^[^/]")
  add_library(${target} STATIC ${L_SOURCES})
  add_library(sphered::${layer} ALIAS ${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>)
  set(deps)
  foreach(d IN LISTS L_DEPENDS)
    list(APPEND deps sphered_${d})
  endforeach()
  target_link_libraries(${target} PUBLIC ${deps} ${L_PUBLIC_LIBS} PRIVATE ${L_PRIVATE_LIBS} sphered_warnings)
  set_property(TARGET ${target} PROPERTY SPHERED_LAYER_DEPENDS "${L_DEPENDS}")
  set_property(GLOBAL APPEND PROPERTY SPHERED_LAYERS ${layer})

  # The link check: this layer's objects, whole, against its declared layers only.
  set(main ${PROJECT_BINARY_DIR}/linkcheck/linkcheck_main.cpp)
  if(NOT EXISTS ${main})
    file(WRITE ${main} "// Generated: the layer link check needs only a main().\nint main() { return 0; }\n")
  endif()
  add_executable(sphered_linkcheck_${layer} ${main})
  target_link_libraries(sphered_linkcheck_${layer} PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,${target}>")
  target_link_options(sphered_linkcheck_${layer} PRIVATE -Wl,--no-undefined)
  set_target_properties(sphered_linkcheck_${layer} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/linkcheck)
endfunction()
