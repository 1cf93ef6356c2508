# Step timer shared by scripts/test.sh, cross.sh and deploy_check.sh (source it):
#   step "what"     prints "=== [elapsed] what" and closes the previous step's timing
#   steps_summary   prints each step's wall time and the total
# Why: CI has a 40-minute budget; every script reports where its time went the same way.
steps_start=$(date +%s) steps_last=$steps_start steps_current="" steps_times=()
step() {
  local now; now=$(date +%s)
  [[ -n "$steps_current" ]] && steps_times+=("$(printf '%5ss  %s' "$((now - steps_last))" "$steps_current")")
  steps_last=$now steps_current="$*"
  printf '\n=== [%4ss] %s\n' "$((now - steps_start))" "$*"
}
steps_summary() {
  step "done"
  printf '%s\n' "${steps_times[@]}"
  printf '%5ss  total\n' "$(( $(date +%s) - steps_start ))"
}
