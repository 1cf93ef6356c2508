# Pipeline benchmarks: SPSC ring vs a mutex+condvar queue, in the same run.
lumaslam_add_benchmark(pipeline_ring_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/pipeline_ring.cpp
                       DEPS lumaslam_pipeline)
