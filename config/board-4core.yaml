# Thread pinning for a 4-core board (Raspberry Pi 4/5, RK3399's A53 cluster, i.MX8M): the three
# pipeline threads on cores 1-3, core 0 left to the kernel, interrupts, the journal and ssh.
# Copy the keys you need into /etc/lumaslam/<camera>.yaml (or use this file as the instance
# config: lumaslam@board-4core), and install the matching systemd drop-in
# /usr/share/doc/lumaslam/examples/cpu-affinity.conf.example (CPUAffinity=1-3): the two must
# agree, or lumaslam runs the threads it cannot place unpinned and reports it (threads[].reason
# in stats.json).

source: v4l2:/dev/video0

threads:
  lock_memory: true
  source:      { cpu: 1, policy: fifo, priority: 45, stack_kib: 256 }
  photometric: { cpu: 2, policy: fifo, priority: 40, stack_kib: 256 }
  tracking:    { cpu: 3, policy: fifo, priority: 35, stack_kib: 1024 }
  mapping:     { cpu: 2, policy: other, priority: 0, stack_kib: 4096 }  # beside the light photometric
