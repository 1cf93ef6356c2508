# End-to-end: the lumaslam binary on real and generated sequences, including bad input.
lumaslam_add_test(integration_run_cli_test
  SOURCES run_cli_test.cpp
  DEPS lumaslam_io nlohmann_json::nlohmann_json OpenCV::core OpenCV::imgcodecs
  LABELS integration TIMEOUT 600)
target_compile_definitions(integration_run_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_run_cli_test lumaslam)
