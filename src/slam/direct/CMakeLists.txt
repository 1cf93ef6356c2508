# The direct (DSO-class) half of the SLAM (DESIGN.md §5): point selection, the shared photometric
# residual and its Jacobians, and coarse-to-fine direct image alignment (tracking). Written by
# hand on Eigen and our SE3 (no packaged library does direct alignment); allocation-free after
# configure().
lumaslam_add_library(lumaslam_direct
  SOURCES pixel_selector.cpp gradient_pyramid.cpp direct_tracker.cpp immature_point.cpp
          marginalization.cpp window.cpp frame_tracker.cpp odometry.cpp two_view.cpp
  DEPS lumaslam_core lumaslam_features lumaslam_photometric spdlog::spdlog)
