# Photometric models (response, vignette) and their estimators from correspondences (OSPC).
lumaslam_add_library(lumaslam_photometric
  SOURCES
    response.cpp
    vignette.cpp
    correction.cpp
    online_calibrator.cpp
    correspondences.cpp
    detail/constrained_lsq.cpp
    detail/level_coverage.cpp
    exposure_estimation.cpp
    hdr_consistency.cpp
    response_estimation.cpp
    validation.cpp
    vignette_estimation.cpp
  DEPS lumaslam_core lumaslam_io fmt::fmt Eigen3::Eigen)
# The rectification kernel runs on every pixel of every frame: -O3 (vectorised multiply loop)
# also in RelWithDebInfo builds, which GCC 12 builds at -O2 without the loop vectoriser.
set_source_files_properties(correction.cpp PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")
