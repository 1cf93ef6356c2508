# Unit tests of the photometric estimators (src/photometric) on synthetic correspondences with
# known truth, and on the real HDR stacks / ShutTUM curves of ../shared/data (those tests skip,
# never pass, when the data is missing).
foreach(t response_estimation vignette_estimation exposure_validation correspondences
          correction level_coverage)
  lumaslam_add_test(photometric_${t}_test SOURCES ${t}_test.cpp
                    DEPS lumaslam_photometric lumaslam_sim LABELS unit)
endforeach()
lumaslam_add_test(photometric_hdr_consistency_test SOURCES hdr_consistency_test.cpp
                  DEPS lumaslam_photometric OpenCV::core OpenCV::imgcodecs LABELS unit)
# Diagnostic driver of the inline calibration on simulated video (not a test; see its header).
add_executable(photometric_ospc_probe ospc_probe.cpp)
target_link_libraries(photometric_ospc_probe PRIVATE lumaslam_options lumaslam_photometric
                      lumaslam_sim lumaslam_features lumaslam_eval lumaslam_pipeline)
target_compile_definitions(photometric_ospc_probe PRIVATE
  LUMASLAM_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
lumaslam_add_test(photometric_online_calibration_e2e_test SOURCES online_calibration_e2e_test.cpp
                  DEPS lumaslam_photometric lumaslam_sim lumaslam_features lumaslam_eval
                       lumaslam_pipeline LABELS unit)
# The barrier QP of the constrained fits (its own binary: it links the allocation counter).
lumaslam_add_test(photometric_barrier_qp_test SOURCES barrier_qp_test.cpp
                  DEPS lumaslam_photometric lumaslam_pipeline lumaslam_alloc_counter LABELS unit)
