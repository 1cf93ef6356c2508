# Core geometry: Lie groups, camera models, rectification, pyramid. Single-threaded: no tsan label.
lumaslam_add_test(core_lie_group_test SOURCES lie_group_test.cpp DEPS lumaslam_core LABELS unit)
lumaslam_add_test(core_camera_test SOURCES camera_test.cpp DEPS lumaslam_core LABELS unit)
lumaslam_add_test(core_rectify_test SOURCES rectify_test.cpp DEPS lumaslam_core LABELS unit)
lumaslam_add_test(core_pyramid_test SOURCES pyramid_test.cpp DEPS lumaslam_core LABELS unit)
