# The simulator behind `lumaslam sim`: scene, textures, camera paths, renderer, sensor chain.
lumaslam_add_library(lumaslam_sim
  SOURCES texture.cpp scene.cpp path.cpp renderer.cpp sensor.cpp simulator.cpp
  DEPS lumaslam_core lumaslam_io lumaslam_photometric OpenCV::core OpenCV::imgproc
       OpenCV::imgcodecs nlohmann_json::nlohmann_json fmt::fmt spdlog::spdlog Eigen3::Eigen)
# Where `--response auto` looks for the EMoR model when neither --data-dir nor
# LUMASLAM_DATA_DIR is given (a developer checkout; an installed binary falls back to the
# built-in curve and says so in truth.json).
target_compile_definitions(lumaslam_sim PRIVATE
  LUMASLAM_DEFAULT_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
