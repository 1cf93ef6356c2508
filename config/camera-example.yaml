# Example camera configuration for the service: copy it to /etc/lumaslam/cam0.yaml and run
#   systemctl enable --now lumaslam@cam0
# (docs/DEPLOYMENT.md). Only the keys that differ from /etc/lumaslam/default.yaml (the built-in
# defaults) are needed; an unknown key or a wrong value stops lumaslam with exit code 2.

# What `lumaslam run` reads: v4l2:/dev/videoN, libcamera:ID or dataset:PATH. A stable name from
# /dev/v4l/by-id/ or /dev/v4l/by-path/ survives re-plugging and renumbering.
source: v4l2:/dev/video0

# The thread table of default.yaml (unpinned, SCHED_FIFO 45/40/35) suits a camera; to pin the
# threads to cores see board-4core.yaml (and the matching CPUAffinity= drop-in).
# player: applies to dataset: sources only (a camera delivers frames at its own rate and a
# full ring drops its oldest frame).
