# Appended to run.yaml by tests/hil/guest.sh when gpio-sim is there: the run drives gpio-sim's
# "cam-trigger-out" line at the camera's rate. vivid runs free (it has no trigger input), so a
# window of half a period matches each frame to the nearest pulse: this checks the trigger
# thread, the matching and the stats of a whole run, not a wired camera's timing. vivid stamps a
# frame about one period after it starts it (its time stamp is ahead of the dequeue): offset one
# period, so that the edge a frame is matched to has happened when the frame arrives.
trigger:
  mode: trigger
  line: cam-trigger-out
  rate_hz: 25
  pulse_us: 5000
  offset_us: 40000
  window_us: 20000
