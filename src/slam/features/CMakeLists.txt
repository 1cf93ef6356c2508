# ORB front end: FAST-9 on a pyramid, grid distribution, rBRIEF, windowed matching, tracks.
# Portable C++ only (no intrinsics, no OpenCV): it runs on the per-frame path, allocation-free
# after configure().
lumaslam_add_library(lumaslam_features
  SOURCES brief_pattern.cpp orb_extractor.cpp matcher.cpp feature_tracker.cpp
  DEPS lumaslam_core)
# The extractor's FAST, suppression and orientation loops are written for the loop vectoriser,
# which GCC 12 runs at -O3 only: RelWithDebInfo (-O2) builds took 19 ms per 640x480 frame vs
# 10 ms at -O3 (bench/features_bench.cpp). Debug builds stay at -O0.
set_source_files_properties(orb_extractor.cpp feature_tracker.cpp matcher.cpp PROPERTIES
  COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")
