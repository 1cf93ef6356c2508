# The direct part's per-frame kernels at 640x480 (point selection, gradient pyramid, tracking one
# frame against a keyframe), beside a float-frame memcpy. Renders its frames with the simulator
# through the unit tests' fixture (tests/unit/slam/direct_fixture.h).
lumaslam_add_benchmark(direct_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/direct_bench.cpp
                       DEPS lumaslam_direct lumaslam_sim lumaslam_photometric)
target_include_directories(direct_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/unit/slam)
target_compile_definitions(direct_bench PRIVATE
  LUMASLAM_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
