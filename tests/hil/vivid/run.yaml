# `lumaslam run` on vivid's webcam input in the HIL VM (tests/hil/guest.sh): 640x480 GREY at
# 25 fps, the most that input gives at this size. The intrinsics (camera.txt) are nominal:
# vivid draws a test pattern, not a scene, so the run checks the live path (capture, stages,
# SIGTERM, outputs), not tracking accuracy.
v4l2:
  pixel_format: GREY
  fps: 25
  input: 0
  controls: request       # exposure/gain of each frame from its completed request
threads:
  lock_memory: false
