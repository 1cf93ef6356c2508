# Unit tests of src/photometric and src/sim. EMoR-dependent tests skip (never pass) when
# ../shared/data is missing.
foreach(t photometric_model render sequence)
  lumaslam_add_test(sim_${t}_test SOURCES ${t}_test.cpp DEPS lumaslam_sim lumaslam_io LABELS unit)
endforeach()
