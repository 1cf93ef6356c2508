# Simulator render speed per preset (DESIGN: >= 30 frames/s at 640x480 on one core), beside a
# memcpy of the same 8-bit frame and the PNG encoding the writer does per frame.
lumaslam_add_benchmark(sim_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/sim_bench.cpp
                       DEPS lumaslam_sim OpenCV::imgcodecs)
