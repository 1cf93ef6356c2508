lumaslam_add_test(app_config_test SOURCES config_test.cpp DEPS lumaslam_app LABELS unit)
lumaslam_add_test(app_service_notifier_test SOURCES service_notifier_test.cpp DEPS lumaslam_app LABELS unit)
lumaslam_add_test(app_source_spec_test SOURCES source_spec_test.cpp DEPS lumaslam_app LABELS unit)
