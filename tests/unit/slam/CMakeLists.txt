# Unit tests of src/slam (the ORB front end). OpenCV is used here only to draw and warp test
# images and as a comparison, never by the library.
lumaslam_add_test(slam_orb_test SOURCES orb_test.cpp
                  DEPS lumaslam_features OpenCV::core OpenCV::imgproc LABELS unit)
lumaslam_add_test(slam_matcher_test SOURCES matcher_test.cpp
                  DEPS lumaslam_features OpenCV::core OpenCV::imgproc LABELS unit)
lumaslam_add_test(slam_tracker_test SOURCES tracker_test.cpp
                  DEPS lumaslam_features lumaslam_sim OpenCV::core OpenCV::imgproc LABELS unit)
# Its own binary: it replaces the process allocator (pipeline/alloc_counter.h).
lumaslam_add_test(slam_features_alloc_test SOURCES alloc_test.cpp
                  DEPS lumaslam_features lumaslam_pipeline lumaslam_alloc_counter OpenCV::core
                       OpenCV::imgproc LABELS unit)
# The direct part (src/slam/direct): residual Jacobians, point selection, direct alignment on
# simulated frames with true depths.
lumaslam_add_test(slam_direct_test SOURCES direct_test.cpp immature_point_test.cpp
                                           marginalization_test.cpp
                  DEPS lumaslam_direct lumaslam_sim lumaslam_photometric LABELS unit)
lumaslam_add_test(slam_direct_tracker_test SOURCES direct_tracker_test.cpp
                  DEPS lumaslam_direct lumaslam_sim lumaslam_photometric LABELS unit)
lumaslam_add_test(slam_direct_alloc_test SOURCES direct_alloc_test.cpp
                  DEPS lumaslam_direct lumaslam_sim lumaslam_photometric lumaslam_pipeline
                       lumaslam_alloc_counter LABELS unit)
# The odometry end to end on simulated frames (its own binary: it links the allocation counter).
lumaslam_add_test(slam_odometry_test SOURCES odometry_test.cpp
                  DEPS lumaslam_direct lumaslam_features lumaslam_sim lumaslam_photometric
                       lumaslam_eval lumaslam_pipeline lumaslam_alloc_counter LABELS unit)
# Two-view initialisation (essential / homography RANSAC, decomposition, triangulation) on
# synthetic correspondences.
lumaslam_add_test(slam_two_view_test SOURCES two_view_test.cpp DEPS lumaslam_direct LABELS unit)
# Its own binary: it replaces the process allocator (pipeline/alloc_counter.h).
lumaslam_add_test(slam_two_view_alloc_test SOURCES two_view_alloc_test.cpp
                  DEPS lumaslam_direct lumaslam_pipeline lumaslam_alloc_counter LABELS unit)
