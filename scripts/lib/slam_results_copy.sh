# shellcheck shell=bash
# The copy of docs/SLAM_RESULTS.md that ends docs/BENCHMARKS.md, in one form for both writers
# (source it): scripts/bench.sh appends it when it rewrites BENCHMARKS.md, scripts/slam_eval.sh
# replaces it after a new SLAM_RESULTS.md, so that the two files do not drift.
#   slam_results_heading    the section's heading line
#   slam_results_section    prints the heading, a blank line and SLAM_RESULTS.md without its title
slam_results_heading="## SLAM end to end (copied from docs/SLAM_RESULTS.md)"
slam_results_section() {
  echo "$slam_results_heading"
  echo
  sed '1{/^# /d}' docs/SLAM_RESULTS.md
}
