lumaslam_add_library(lumaslam_core
  SOURCES camera_spec.cpp camera.cpp rectify.cpp
  DEPS Eigen3::Eigen tl::expected)
