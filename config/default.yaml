# lumaslam default configuration.
# Every key is validated at start-up: a wrong type, a value out of range or an unknown key stops
# the program with exit code 2 and a message naming the file, line, key and what is expected.
# A --config file only needs the keys it changes; the rest keep the values below.

# source: v4l2:/dev/video0   # what `lumaslam run` reads when --source is not given (dataset:PATH,
#                             # v4l2:/dev/videoN, libcamera:ID); a service's config names its camera

pipeline:
  pool_slots: 24          # frame slots allocated at start-up (the memory bound of the frame path)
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

photometric:
  mode: auto              # auto: file when the dataset has pcalib.txt/vignette.png, else off; file; off

player:
  realtime: false         # pace dataset playback at the recorded frame rate (drops instead of lagging)
  max_frames: 0           # 0: the whole sequence

output:
  progress_interval_s: 1.0  # how often the terminal progress line is refreshed (0: never)
