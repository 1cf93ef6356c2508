lumaslam_add_library(lumaslam_core
  SOURCES camera_spec.cpp
  DEPS Eigen3::Eigen tl::expected)
