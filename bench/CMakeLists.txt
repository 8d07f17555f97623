find_package(benchmark REQUIRED)
# Optional (SPHERED_BUILD_BENCHMARKS): a build without Google Benchmark skips them.
# Benchmarks print figures; they are never part of the pass/fail test suite.
foreach(b pipeline_bench modbus_bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${b}.cpp)
    add_executable(${b} ${b}.cpp)
    target_link_libraries(${b} PRIVATE sphered::app sphered::eval sphered::sim PkgConfig::MODBUS benchmark::benchmark sphered_warnings)
  endif()
endforeach()
