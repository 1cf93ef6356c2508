# Google Benchmark programs; results are written into docs/BENCHMARKS.md by scripts/bench.sh.
# Each module's benchmarks live in bench/<module>.cmake (every such file is included).
file(GLOB bench_parts CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
list(SORT bench_parts)
foreach(f IN LISTS bench_parts)
  include(${f})
endforeach()
