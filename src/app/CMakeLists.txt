# The built-in defaults are config/default.yaml itself, compiled in, so defaults live in one file.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/default.yaml)
file(READ ${PROJECT_SOURCE_DIR}/config/default.yaml LUMASLAM_DEFAULT_CONFIG_YAML)
configure_file(default_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/app/default_config.h @ONLY)

lumaslam_add_library(lumaslam_app
  SOURCES config.cpp source_spec.cpp sim_source.cpp run_input.cpp run_command.cpp probe_command.cpp sim_command.cpp eval_command.cpp
          service_notifier.cpp calibration_files.cpp calibrate_command.cpp
  DEPS lumaslam_core lumaslam_io lumaslam_eval lumaslam_sim lumaslam_pipeline
       lumaslam_pipeline_player lumaslam_v4l2 lumaslam_libcamera lumaslam_gpio yaml-cpp fmt::fmt spdlog::spdlog nlohmann_json::nlohmann_json
       CLI11::CLI11 PkgConfig::LIBSYSTEMD)
target_include_directories(lumaslam_app PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_compile_definitions(lumaslam_app PRIVATE LUMASLAM_VERSION="${PROJECT_VERSION}")

add_executable(lumaslam main.cpp)
target_link_libraries(lumaslam PRIVATE lumaslam_app lumaslam_alloc_counter CLI11::CLI11 spdlog::spdlog)
target_compile_definitions(lumaslam PRIVATE LUMASLAM_VERSION="${PROJECT_VERSION}")
install(TARGETS lumaslam RUNTIME DESTINATION bin)
