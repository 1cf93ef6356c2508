# The built-in defaults are config/default.yaml itself, compiled in, so defaults live in one file.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/default.yaml)
file(READ ${PROJECT_SOURCE_DIR}/config/default.yaml LUMASLAM_DEFAULT_CONFIG_YAML)
configure_file(default_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/app/default_config.h @ONLY)

lumaslam_add_library(lumaslam_app
  SOURCES config.cpp
  DEPS lumaslam_core yaml-cpp fmt::fmt)
target_include_directories(lumaslam_app PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
