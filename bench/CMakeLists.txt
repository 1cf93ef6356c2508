# Google Benchmark programs; results are written into docs/BENCHMARKS.md by scripts/bench.sh.
foreach(f IN ITEMS core io pipeline sim)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${f}.cmake)
    include(${CMAKE_CURRENT_SOURCE_DIR}/${f}.cmake)
  endif()
endforeach()
