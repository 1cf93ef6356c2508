# Photometric models (response, vignette); the online calibration (issue 5) grows here.
lumaslam_add_library(lumaslam_photometric
  SOURCES response.cpp vignette.cpp
  DEPS lumaslam_core fmt::fmt)
