# ORB front end per 640x480 frame (const preset): our extractor beside OpenCV's ORB and a memcpy
# of the frame in the same run; windowed matching and the whole tracker step.
lumaslam_add_benchmark(features_bench SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/features_bench.cpp
                       DEPS lumaslam_features lumaslam_sim OpenCV::core OpenCV::features2d)
