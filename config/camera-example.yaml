# Example camera configuration for the service: copy it to /etc/lumaslam/cam0.yaml and run
#   systemctl enable --now lumaslam@cam0
# (docs/DEPLOYMENT.md). Only the keys that differ from /etc/lumaslam/default.yaml (the built-in
# defaults) are needed; an unknown key or a wrong value stops lumaslam with exit code 2.

# What `lumaslam run` reads: v4l2:/dev/videoN, libcamera:ID or dataset:PATH. A stable name from
# /dev/v4l/by-id/ or /dev/v4l/by-path/ survives re-plugging and renumbering.
source: v4l2:/dev/video0

# The camera's intrinsics, DSO's camera.txt format (docs/CAMERAS.md). camera-example.txt holds
# nominal values for a 640x480 camera with a ~62 degree horizontal field of view: replace them
# with your lens's calibration. A pcalib.txt / vignette.png beside the file are used by
# `photometric: {mode: file}`; without them the inline calibration (mode online) estimates both.
camera: /etc/lumaslam/camera-example.txt
v4l2:
  fps: 30
  exposure: auto          # auto exposure: the inline calibration follows it per frame

# The thread table of default.yaml (unpinned, SCHED_FIFO 45/40/35) suits a camera; to pin the
# threads to cores see board-4core.yaml (and the matching CPUAffinity= drop-in).
# player: applies to dataset: sources only (a camera delivers frames at its own rate and a
# full ring drops its oldest frame).
