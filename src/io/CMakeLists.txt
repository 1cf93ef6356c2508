# Dataset and file I/O: TUM monoVO / EuRoC readers, DSO calibration files, trajectories, PLY.
lumaslam_add_library(lumaslam_io
  SOURCES
    atomic_file.cpp
    camera_file.cpp
    data_dir.cpp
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
# Where optional reference data (EMoR) is looked for when neither a configured folder nor
# LUMASLAM_DATA_DIR is given: the developer checkout's ../shared/data.
set_source_files_properties(data_dir.cpp PROPERTIES COMPILE_DEFINITIONS
  LUMASLAM_DEFAULT_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
