# Rectification with the baked tables (DESIGN §9: within 2x of a plain memcpy of the frame).
lumaslam_add_benchmark(photometric_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/photometric_bench.cpp
                       DEPS lumaslam_photometric)
