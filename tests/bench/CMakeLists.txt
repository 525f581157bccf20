# Benchmarks (Google Benchmark): not tests. Each area adds its own fragment.
if(NOT DSERVO_BENCH)
  return()
endif()
find_package(benchmark REQUIRED)
file(GLOB bench_fragments CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${bench_fragments})
  include(${f})
endforeach()
