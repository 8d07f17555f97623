# One folder per capture backend; each guards itself on its CMake option.
if(SPHERED_WITH_ARAVIS)
  add_subdirectory(aravis)
endif()
