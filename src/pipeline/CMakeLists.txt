# Fixed-memory frame pipeline: pool, SPSC rings, thread table, stages, runner, shutdown.
lumaslam_add_library(lumaslam_pipeline
  SOURCES
    alloc_counter_fallback.cpp
    exposure_control.cpp
    frame_pool.cpp
    frontend_stage.cpp odometry_stage.cpp
    inline_calibration.cpp
    photometric_stage.cpp
    runner.cpp
    shutdown.cpp
    thread_table.cpp
  DEPS lumaslam_core lumaslam_photometric lumaslam_features lumaslam_direct spdlog::spdlog Threads::Threads)

# The dataset player codes against io/dataset.h only (it calls the io::Dataset virtuals, not
# io::openDataset), so it links lumaslam_io only when that target exists: the player and its
# tests build while the io module is still being written.
lumaslam_add_library(lumaslam_pipeline_player
  SOURCES dataset_player.cpp
  DEPS lumaslam_pipeline $<TARGET_NAME_IF_EXISTS:lumaslam_io>)

# Counting allocator (alloc_counter.h). OBJECT library: its malloc/operator new definitions must
# land in the executable itself. Link it only from executables (the app, the allocation test).
add_library(lumaslam_alloc_counter OBJECT alloc_counter.cpp)
target_include_directories(lumaslam_alloc_counter PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(lumaslam_alloc_counter PUBLIC lumaslam_options)
