# One place for warning flags, applied to every target of ours via sphered_set_warnings().
add_library(sphered_warnings INTERFACE)
target_compile_options(sphered_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Wunused
  -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
if(SPHERED_WERROR)
  target_compile_options(sphered_warnings INTERFACE -Werror)
endif()
