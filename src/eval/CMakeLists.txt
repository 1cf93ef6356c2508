# Trajectory and photometric-calibration evaluation (`lumaslam eval`): association, alignment,
# metrics, SVG plot, report table. Pure functions on io::Trajectory; inputs.cpp is the only file
# that reads files.
lumaslam_add_library(lumaslam_eval
  SOURCES
    alignment.cpp
    association.cpp
    inputs.cpp
    photometric_metrics.cpp
    report.cpp
    svg_plot.cpp
    trajectory_metrics.cpp
  DEPS lumaslam_core lumaslam_io Eigen3::Eigen fmt::fmt nlohmann_json::nlohmann_json)
