# Every test here is threaded or feeds threaded code: the TSan build runs them all (label tsan).
set_property(DIRECTORY APPEND PROPERTY LABELS tsan)
# Unit tests of src/pipeline. Threaded ones carry the `tsan` label (the TSan build runs them).
lumaslam_add_test(pipeline_ring_test SOURCES ring_test.cpp DEPS lumaslam_pipeline
                  LABELS unit)
lumaslam_add_test(pipeline_pool_test SOURCES pool_test.cpp DEPS lumaslam_pipeline LABELS unit)
lumaslam_add_test(pipeline_stages_test SOURCES stages_test.cpp DEPS lumaslam_pipeline
                  LABELS unit)
lumaslam_add_test(pipeline_runner_test SOURCES runner_test.cpp DEPS lumaslam_pipeline
                  LABELS unit)
lumaslam_add_test(pipeline_triple_buffer_test SOURCES triple_buffer_test.cpp DEPS lumaslam_pipeline
                  LABELS unit)
lumaslam_add_test(pipeline_inline_calibration_test SOURCES inline_calibration_test.cpp
                  DEPS lumaslam_pipeline LABELS unit)
lumaslam_add_test(pipeline_frontend_test SOURCES frontend_test.cpp DEPS lumaslam_pipeline
                  LABELS unit)
lumaslam_add_test(pipeline_exposure_control_test SOURCES exposure_control_test.cpp
                  DEPS lumaslam_pipeline LABELS unit)
lumaslam_add_test(pipeline_thread_table_test SOURCES thread_table_test.cpp
                  DEPS lumaslam_pipeline LABELS unit)

# Stress: 2,000,000 frames through source -> 2 stages with 4-entry rings (and 1,000,000 with a
# tight pool), in the TSan build too: ~20-25 s there on a loaded 2-core box. Lower
# LUMASLAM_STRESS_FRAMES here (TSan branch) if a slower CI machine needs it.
lumaslam_add_test(pipeline_stress_test SOURCES stress_test.cpp DEPS lumaslam_pipeline
                  LABELS unit TIMEOUT 120)
target_compile_definitions(pipeline_stress_test PRIVATE LUMASLAM_STRESS_FRAMES=2000000)

lumaslam_add_test(pipeline_player_test SOURCES player_test.cpp DEPS lumaslam_pipeline_player
                  LABELS unit)

# The allocation test is its own binary: it replaces the process allocator.
lumaslam_add_test(pipeline_alloc_test SOURCES alloc_test.cpp
                  DEPS lumaslam_pipeline_player lumaslam_alloc_counter LABELS unit)

# The odometry's tracking and mapping stages on their threads (simulated frames end to end).
lumaslam_add_test(pipeline_slam_stages_test SOURCES slam_stages_test.cpp
                  DEPS lumaslam_pipeline lumaslam_direct lumaslam_sim lumaslam_photometric
                       lumaslam_eval LABELS unit TIMEOUT 300)
