# The simulator behind `lumaslam sim`: scene, textures, camera paths, renderer, sensor chain.
lumaslam_add_library(lumaslam_sim
  SOURCES texture.cpp scene.cpp path.cpp renderer.cpp sensor.cpp simulator.cpp
  DEPS lumaslam_core lumaslam_io lumaslam_photometric OpenCV::core OpenCV::imgproc
       OpenCV::imgcodecs nlohmann_json::nlohmann_json fmt::fmt spdlog::spdlog Eigen3::Eigen)
