# Core geometry benchmarks: Lie groups, camera projection, rectification remap, pyramid build.
lumaslam_add_benchmark(core_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/core_bench.cpp DEPS lumaslam_core)
