# lumaslam default configuration.
# Every key is validated at start-up: a wrong type, a value out of range or an unknown key stops
# the program with exit code 2 and a message naming the file, line, key and what is expected.
# A --config file only needs the keys it changes; the rest keep the values below.

# source: v4l2:/dev/video0   # what `lumaslam run` reads when --source is not given (dataset:PATH,
#                             # v4l2:/dev/videoN, libcamera:ID); a service's config names its camera

pipeline:
  pool_slots: 40          # frame slots allocated at start-up (the memory bound of the frame path;
                          # 4 x ring_capacity + 5 keeps every ring of the 4 stages fillable)
  ring_capacity: 8        # entries per inter-stage ring, a power of two; a full ring drops its oldest frame
  pyramid_levels: 5       # image pyramid levels per frame
  warmup_frames: 30       # frames after which the per-frame path must not allocate (counted in stats.json)

# One table for every thread (DESIGN.md §2). cpu: core index or -1 for any; policy: other, fifo
# or rr; priority: 1..49 for fifo/rr (kept below 50 as PREEMPT_RT advises), 0 for other.
# Where the process may not pin or raise priority, the thread falls back to normal scheduling
# and the reason is logged and written to stats.json.
threads:
  lock_memory: true       # mlockall + stack prefault when permitted
  source:      { cpu: -1, policy: fifo, priority: 45, stack_kib: 256 }
  photometric: { cpu: -1, policy: fifo, priority: 40, stack_kib: 256 }
  tracking:    { cpu: -1, policy: fifo, priority: 35, stack_kib: 1024 }
  mapping:     { cpu: -1, policy: other, priority: 0, stack_kib: 4096 }  # throughput, not latency
  calibration: { cpu: -1, policy: other, priority: 0, stack_kib: 1024 }  # off the frame path
  trigger:     { cpu: -1, policy: fifo, priority: 47, stack_kib: 64 }     # GPIO pulses/edges (trigger.mode)

# Photometric correction (DESIGN.md §4; docs/CALIBRATION.md): I' = g[M] * invV(x) / e.
photometric:
  mode: auto              # auto: file when the dataset has pcalib.txt/vignette.png, else off;
                          # file; off; online: inline calibration (OSPC) from the stream
  normalize_exposure: true  # divide by the exposure (relative to the first frame's)
  saturated_from: 255     # raw levels >= this are the sensor's clip: they keep the first frame's
                          # exposure scale, so a clipped surface keeps one brightness; 256: off
  # The inline calibration (mode online, and `lumaslam calibrate`):
  until_validated: estimate # frames before validation: estimate (best so far) or uncorrected
  republish_change: 0.0   # hold back an estimate that moves corrected images by less than this
                          # (relative, beyond a common scale) from the last tables; 0: publish all
  response_model: auto    # auto: emor when emor/invemor.txt is found (LUMASLAM_DATA_DIR), else
                          # quadratic (the paper's closed form); emor; quadratic
  emor_coefficients: 5    # EMoR basis functions (1..25)
  vignette_before_response: true  # while no exposure change allows a response fit, fit the
                          # vignette alone on raw values and publish it with a linear LUT
  validation_threshold: 0.01  # a pair is good when its re-predicted exposure ratio is within 1 %
  validation_pairs: 30    # good pairs in a row that freeze and bake the calibration
  validation_misses: 2    # of those, how many may be over the threshold (0: strictly in a row)
  vignette_pairs: 144     # frame pairs kept for the vignette fit (memory: max_features x 9 samples
                          # x 16 B each, 12 MiB at 600 features)
  vignette_max_ratio: auto  # a vignette pair's two exposures differ by at most this factor
                          # (0: any). auto: 1.42 under lumaslam's exposure control, whose sweep
                          # makes pairs of very different exposure (worse vignette samples),
                          # else any (docs/CALIBRATION.md, "lumaslam's exposure control")
  vignette_weighting: noise  # noise: each sample by its expected noise (g'(M)); uniform: all
                          # as relative errors
  vignette_refine: similarity  # a vignette pair's windows are aligned by a similarity (shift,
                          # scale, rotation: the feature may have been approached) or a shift
  response_store: coverage  # when its 48 frame pairs are full, a new response pair replaces
                          # the one whose grey levels the others cover best (coverage) or the
                          # oldest (fifo)
  failure_median: 0.03    # median error over the recent pairs that re-opens a frozen calibration
  history_frames: 36      # frames kept by the calibrator (raw image + tracks; memory bound)
  vignette_gap: 30        # frames between the two frames of a vignette pair (< history_frames)
  estimate_every: 10      # frames between re-estimations until validated
  max_features: 600       # ORB features tracked per frame for the correspondences
  persist: true           # save the validated calibration in <out>/photometric and start from
                          # it next time (re-checked against the first frames)

features:
  track: auto             # ORB tracking on the tracking thread: auto (when --photometric online
                          # needs the tracks) or always (max_features: photometric.max_features)
  downscale: -1           # with --photometric online: 0 on the full frame, 1 on the frame halved
                          # (2x2 mean; about a quarter of the cost); -1 halved when the SLAM
                          # runs halved (slam.preset embedded). Otherwise the full frame.

# The SLAM (docs/DIRECT.md): direct visual odometry on the corrected frames, initialised from
# the ORB tracks (which it turns on).
slam:
  enabled: true
  preset: default         # default: ~2000 active points, 7 keyframes at 640x480; embedded: ~800,
                          # 5 at 320x240 (half resolution)
  active_points: 0        # 0: the preset's
  keyframes: 0            # sliding-window size (2..8), 0: the preset's
  candidates: 0           # candidate points selected per keyframe, 0: the preset's
  activation_pixel_interval: -1  # px: when the window is short of points after activating the
                          # ones with tight depth intervals, also those whose last trace left
                          # them within this many px along the epipolar line (a pan: no
                          # parallax yet); 0: off; -1: the preset's (default 0, embedded 8)
  max_frames: 200000      # trajectory records kept (the memory bound of trajectory.txt)
  downscale: -1           # 0: full resolution, 1: half (pyramid level 1); -1: the preset's
                          # (default 0, embedded 1 when the half is at least 160x120)
  mapping: auto           # the mapping thread: async (tracking never waits for it), sync
                          # (tracking waits for the previous frame's mapping: deterministic, for
                          # datasets replayed as fast as possible; not with player.realtime), or
                          # auto: sync for such a replay, async at a camera's pace
  max_backlog: 2          # async, real time: frames behind beyond which the mapping only
                          # records frames that are not keyframes (no tracing into them)
  max_lead: 2             # async, dataset replayed as fast as possible: frames the tracking may
                          # run ahead of the mapping before it waits (a camera's pace allows
                          # about this many during a keyframe's optimisation)

# A live camera (--source v4l2:/dev/videoN). Its intrinsics come from a DSO camera.txt; the
# pcalib.txt / vignette.png beside that file are what --photometric file uses (docs/CAMERAS.md).
# camera: /etc/lumaslam/cam0/camera.txt
v4l2:
  width: 0                # capture size; 0: the camera file's size
  height: 0
  pixel_format: auto      # auto (Y16, Y12, Y10, GREY, YUYV: the first the device offers) or one
  fps: 30                 # requested frame rate (0: leave the driver's)
  input: -1               # VIDIOC_S_INPUT index (-1: leave the current input)
  buffers: 4              # mmap buffers queued in the driver (2..32)
  exposure: leave         # leave | auto | manual (exposure_us, set at open and after each reopen)
  exposure_us: 0
  exposure_unit_us: 0     # µs per unit of V4L2_CID_EXPOSURE (driver-defined; 0 = unknown: frames
                          # are flagged exposure-unknown); V4L2_CID_EXPOSURE_ABSOLUTE needs none
  gain: -1                # -1: leave (auto gain as it is); >= 0: auto gain off, this value
  gain_scale: 1           # frame metadata gain = control value x gain_scale (driver units)
  controls: read          # per-frame exposure/gain: read (G_CTRL after each frame: the current
                          # value) | request (Request API: the values applied to that very frame;
                          # needs a driver with requests, e.g. vivid; docs/CAMERAS.md)
  # media_device: /dev/media0  # request mode: the media device (default: the video node's own)
  timeout_ms: 1000        # no frame for this long is one timeout ...
  timeouts_before_reopen: 3  # ... and this many in a row close and reopen the device
  reopen_backoff_ms: 100  # first reopen attempt after a fault (EIO, unplug, timeouts), doubling
  reopen_backoff_max_ms: 5000
  max_reopen_attempts: 0  # per fault; 0: keep trying (the service runs on, reporting the state)

# A camera through libcamera (--source libcamera:ID or libcamera:INDEX; `lumaslam probe --source
# libcamera:` lists them). Intrinsics as for v4l2 (camera: / --camera); docs/CAMERAS.md.
libcamera:
  pixel_format: auto      # auto (R8, YUV420, NV12, YUYV, BGR888, RGB888: the first the camera
                          # takes; colour becomes BT.601 luma) or one of them
  buffers: 4              # frame buffers, one reusable request each (2..32)
  fps: 30                 # FrameDurationLimits, when the camera has the control (0: leave)
  exposure: leave         # leave | auto | manual (exposure_us; needs an ExposureTime control)
  exposure_us: 0
  gain: -1                # -1: leave; >= 0: AnalogueGain, when the camera has it
  timeout_ms: 1000        # no frame for this long is counted as a timeout
  reacquire_backoff_ms: 100  # a camera that disconnects is re-acquired by id when libcamera
  reacquire_backoff_max_ms: 5000  # sees it again; attempts back off, doubling
  max_reacquire_attempts: 0  # per disconnect; 0: keep trying

# Who sets a live camera's exposure (docs/CALIBRATION.md, "lumaslam's exposure control").
# camera: the camera (exposure: auto / manual / leave above). lumaslam: an auto-exposure of
# lumaslam's own, asked of the camera frame by frame, with a sweep on top while the inline
# calibration is not validated, so that the response is seen over the whole range of grey levels.
# Needs a source that takes a per-frame exposure: v4l2 with controls: request and exposure: manual
# (or leave), libcamera with exposure: manual, or a GPIO trigger in pulse-width mode
# (trigger.mode: trigger, exposure_from_pulse: true, no pulse_plan_us); `run` says so otherwise.
exposure_control:
  mode: camera            # camera | lumaslam
  target_mean: 105        # grey level the auto-exposure holds (sampled mean of the raw frame)
  smoothing: 0.35         # fraction of the way to the ideal exposure per frame (in log)
  min_us: 50
  max_us: 0               # 0: the frame period (1 / fps), the longest exposure the rate allows
  sweep_octaves: 3        # full span of the calibration sweep, log2(longest / shortest); 0: none
  sweep_period_s: 8
  sweep_steps: 8          # the sweep's sine held in this many steps per period; 0: smooth

# A GPIO line beside the camera (libgpiod; docs/CAMERAS.md "Trigger wiring"). trigger: drive an
# output with one pulse per frame (a camera in external-trigger mode exposes on it); strobe: watch
# an input (the camera's strobe / exposure-active output). Either way each frame is matched to its
# edge (by time within the window, and by sequence) and stats.json source.trigger counts the
# frames and edges that found no partner.
trigger:
  mode: off               # off | trigger | strobe
  # chip: gpiochip0       # name, /dev path, number or label; absent: find the line by name
  # line: cam-trigger     # an offset on the chip, or a line name (gpioinfo lists them)
  active_low: false
  rate_hz: 0              # trigger: pulses per second (0: v4l2.fps)
  pulse_us: 1000          # trigger: pulse width (the exposure, for pulse-width trigger modes)
  # pulse_plan_us: [2500, 5000, 10000]  # trigger: an exposure plan, widths cycled pulse by pulse
  exposure_from_pulse: false  # trigger: frames the driver reports without exposure take their
                              # pulse's width (a camera exposing for the pulse width)
  edge: rising            # strobe: rising | falling
  offset_us: 0            # how long after its edge the driver stamps a frame (0: start of exposure)
  window_us: 5000         # the edge is within +- this of the expected time, or the frame has none
  pending_edges: 64       # edges held for matching (memory bound)

player:
  realtime: false         # pace dataset playback at the recorded frame rate (drops instead of lagging)
  max_frames: 0           # 0: the whole sequence

output:
  progress_interval_s: 1.0  # how often the terminal progress line is refreshed (0: never)
