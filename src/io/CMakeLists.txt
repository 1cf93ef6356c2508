# Dataset and file I/O: TUM monoVO / EuRoC readers, DSO calibration files, trajectories, PLY.
lumaslam_add_library(lumaslam_io
  SOURCES
    atomic_file.cpp
    camera_file.cpp
    dataset.cpp
    euroc.cpp
    image_decode.cpp
    photometric_files.cpp
    ply.cpp
    text_util.cpp
    trajectory.cpp
    tum_monovo.cpp
  DEPS lumaslam_core OpenCV::core OpenCV::imgcodecs yaml-cpp PkgConfig::LIBZIP Eigen3::Eigen
       spdlog::spdlog)
