# Unit tests of src/io. Real-data tests skip (not pass) when ../shared/data is missing.
foreach(t atomic_file camera_file photometric_files tum_monovo euroc trajectory ply)
  lumaslam_add_test(io_${t}_test SOURCES ${t}_test.cpp DEPS lumaslam_io LABELS unit)
endforeach()
