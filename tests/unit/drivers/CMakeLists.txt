# Unit tests of drivers/: the pure parts (pixel conversion, the recovery state machine, the GPIO
# edge matcher). The device paths are tested against real kernel drivers in tests/hil.
lumaslam_add_test(drivers_pixel_format_test SOURCES pixel_format_test.cpp DEPS lumaslam_v4l2
                  LABELS unit)
lumaslam_add_test(drivers_recovery_test SOURCES recovery_test.cpp DEPS lumaslam_driver_common
                  LABELS unit)
lumaslam_add_test(drivers_edge_matcher_test SOURCES edge_matcher_test.cpp DEPS lumaslam_gpio
                  LABELS unit)
lumaslam_add_test(drivers_sequence_test SOURCES sequence_test.cpp DEPS lumaslam_driver_common
                  LABELS unit)
