# Unit tests of src/eval. The reference-figure tests read ../shared/data and skip (never pass)
# when it is missing.
foreach(t association alignment trajectory_metrics photometric_metrics inputs svg_plot report
          reference)
  lumaslam_add_test(eval_${t}_test SOURCES ${t}_test.cpp DEPS lumaslam_eval LABELS unit)
endforeach()
