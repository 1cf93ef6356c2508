# End-to-end: the lumaslam binary on real and generated sequences, including bad input.
lumaslam_add_test(integration_run_cli_test
  SOURCES run_cli_test.cpp
  DEPS lumaslam_io nlohmann_json::nlohmann_json OpenCV::core OpenCV::imgcodecs
  LABELS integration TIMEOUT 600)
target_compile_definitions(integration_run_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_run_cli_test lumaslam)

# `lumaslam eval` through the binary: reference figures in its JSON, plot, exit codes.
lumaslam_add_test(integration_eval_cli_test
  SOURCES eval_cli_test.cpp
  DEPS lumaslam_io nlohmann_json::nlohmann_json
  LABELS integration TIMEOUT 300)
target_compile_definitions(integration_eval_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_eval_cli_test lumaslam)

# `lumaslam sim` through the binary, and `run` on what it wrote.
lumaslam_add_test(integration_sim_cli_test
  SOURCES sim_cli_test.cpp
  DEPS lumaslam_io nlohmann_json::nlohmann_json
  LABELS integration TIMEOUT 300)
target_compile_definitions(integration_sim_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_sim_cli_test lumaslam)

# `lumaslam run` under a fake systemd notification socket: READY/WATCHDOG/STOPPING, SIGTERM.
lumaslam_add_test(integration_service_cli_test
  SOURCES service_cli_test.cpp
  DEPS lumaslam_io nlohmann_json::nlohmann_json
  LABELS integration TIMEOUT 300)
target_compile_definitions(integration_service_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_service_cli_test lumaslam)

# `lumaslam calibrate` and `run --photometric online`: DSO files, truth figures, persistence.
lumaslam_add_test(integration_calibrate_cli_test
  SOURCES calibrate_cli_test.cpp
  DEPS lumaslam_io nlohmann_json::nlohmann_json OpenCV::core OpenCV::imgcodecs
  LABELS integration TIMEOUT 900)
target_compile_definitions(integration_calibrate_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_calibrate_cli_test lumaslam)

# The SLAM through the binary: sim -> run -> eval, accuracy bounds, outputs, determinism.
lumaslam_add_test(integration_slam_cli_test
  SOURCES slam_cli_test.cpp
  DEPS nlohmann_json::nlohmann_json
  LABELS integration TIMEOUT 900)
target_compile_definitions(integration_slam_cli_test PRIVATE LUMASLAM_BINARY="$<TARGET_FILE:lumaslam>")
add_dependencies(integration_slam_cli_test lumaslam)
