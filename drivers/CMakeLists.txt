# Hardware sources behind pipeline::FrameSource (DESIGN.md §6). Headers are included as
# "common/...", "v4l2/...": the drivers/ directory is on the include path of these targets.
lumaslam_add_library(lumaslam_driver_common SOURCES common/recovery.cpp common/sequence.cpp DEPS lumaslam_core)
target_include_directories(lumaslam_driver_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# V4L2 needs only the kernel's UAPI headers (linux-libc-dev), present wherever libc6-dev is.
lumaslam_add_library(lumaslam_v4l2
  SOURCES v4l2/pixel_format.cpp v4l2/v4l2_source.cpp v4l2/probe.cpp
  DEPS lumaslam_driver_common lumaslam_pipeline fmt::fmt spdlog::spdlog)

# GPIO trigger / strobe beside a camera: libgpiod's v1 API (Debian 12: libgpiod 1.6).
pkg_check_modules(LIBGPIOD REQUIRED IMPORTED_TARGET libgpiod<2)
lumaslam_add_library(lumaslam_gpio
  SOURCES gpio/gpio_line.cpp gpio/edge_matcher.cpp gpio/triggered_source.cpp
  DEPS lumaslam_driver_common lumaslam_pipeline PkgConfig::LIBGPIOD fmt::fmt spdlog::spdlog)

# libcamera (Debian 12: 0.0.3). Its headers are included as <libcamera/...> from the package's
# include directory; ours is "libcamera/libcamera_source.h" (no file name in common).
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)
lumaslam_add_library(lumaslam_libcamera
  SOURCES libcamera/libcamera_source.cpp
  DEPS lumaslam_v4l2 lumaslam_pipeline PkgConfig::LIBCAMERA fmt::fmt spdlog::spdlog)
