#!/bin/busybox sh
# Runs inside the HIL VM (tests/hil/init.sh), outside the target root $R: busybox's modprobe
# loads the kernel's modules; the project's binaries run in $R (chroot) at their own paths.
# Exit status: 0 when every step passed. Results and logs go to $OUT (BUILD/hil-ARCH): the
# binaries see it there, this script (outside the root) as $R$OUT.
set -u
inroot() { chroot "$R" /.hil/busybox env -i PATH=/usr/bin:/bin HOME=/tmp "$@"; }
uptime_s() { cut -d' ' -f1 /proc/uptime; }
fails=0
step() { echo "guest: [$(uptime_s) s] $*"; }
check() {  # check NAME STATUS
  if [ "$2" -eq 0 ]; then step "PASS $1"; else step "FAIL $1 (status $2)"; fails=$((fails + 1)); fi
}

step "$ARCH kernel $KVER up"
VIVID_OPTS="n_devs=1 node_types=0x1"
load_vivid() {
  modprobe vivid $VIVID_OPTS || return 1
  i=0; while [ ! -e /dev/video0 ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
  [ -e /dev/video0 ]
}
load_vivid || { step "modprobe vivid failed"; exit 1; }
step "vivid loaded: $(ls /dev/video*)"

# The driver tests. The replug test asks for an unplug + replug by creating $REQ: this loop
# unbinds vivid's platform device and binds it again 2 s later.
REQ=/tmp/hil-replug-request
PDEV=/sys/bus/platform/drivers/vivid
rm -f "$R$REQ" /tmp/hil-tests-done
(
  while [ ! -e "$R$REQ" ]; do sleep 0.1; [ -e /tmp/hil-tests-done ] && exit 0; done
  step "replug requested: unbind vivid.0"
  echo vivid.0 >$PDEV/unbind || step "unbind failed"
  sleep 2
  echo vivid.0 >$PDEV/bind && step "vivid.0 bound again: $(ls /dev/video* 2>&1)" || step "bind failed"
) &
watcher=$!
[ -n "${HIL_SKIP_DRIVER_TESTS:-}" ] || inroot env LUMASLAM_HIL_VIDEO=/dev/video0 LUMASLAM_HIL_REPLUG_REQUEST=$REQ \
  "$BUILD/tests/hil/hil_v4l2_test" --gtest_output="xml:$OUT/hil_v4l2_test.xml"
check hil_v4l2_test $?
touch /tmp/hil-tests-done
wait $watcher 2>/dev/null

# The exposure read-back on vivid_exp (vivid with an exposure control, built by scripts/hil.sh):
# the stock module out (its dependencies stay loaded), vivid_exp in.
if [ -f /kernel/lumaslam-extra/vivid_exp.ko ]; then
  rmmod vivid && insmod /kernel/lumaslam-extra/vivid_exp.ko $VIVID_OPTS
  i=0; while [ ! -e /dev/video0 ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
  step "vivid_exp loaded: $(ls /dev/video* 2>&1)"
  inroot env LUMASLAM_HIL_VIDEO=/dev/video0 LUMASLAM_HIL_EXPOSURE=1 \
    "$BUILD/tests/hil/hil_v4l2_test" --gtest_filter='V4l2Hil.Exposure*' \
    --gtest_output="xml:$OUT/hil_v4l2_exposure_test.xml"
  check "hil_v4l2_test on vivid_exp (exposure read back)" $?
else
  step "SKIP exposure read-back: no vivid_exp.ko for this architecture (docs/CAMERAS.md)"
fi

# GPIO: gpio-sim (built by scripts/hil.sh) with one chip of 8 lines; lines 0 and 1 are named as
# a camera's trigger input and strobe output would be wired.
X=/kernel/lumaslam-extra
GPIO_LABEL=lumaslam-sim
GPIO_SYSFS=""
setup_gpio_sim() {
  [ -f $X/gpio-sim.ko ] || { step "SKIP GPIO: no gpio-sim.ko for this kernel (scripts/hil.sh log)"; return 1; }
  modprobe configfs 2>/dev/null
  insmod $X/irq_sim.ko && insmod $X/gpio-sim.ko || return 1
  grep -q ' /sys/kernel/config ' /proc/mounts || mount -t configfs none /sys/kernel/config || return 1
  C=/sys/kernel/config/gpio-sim/lumaslam
  mkdir $C $C/bank0 $C/bank0/line0 $C/bank0/line1 || return 1
  echo 8 >$C/bank0/num_lines && echo $GPIO_LABEL >$C/bank0/label &&
    echo cam-trigger-out >$C/bank0/line0/name && echo cam-strobe-in >$C/bank0/line1/name &&
    echo 1 >$C/live || return 1
  GPIO_SYSFS=/sys/devices/platform/$(cat $C/dev_name)/$(cat $C/bank0/chip_name)
  [ -d "$GPIO_SYSFS" ] && step "gpio-sim: $(cat $C/bank0/chip_name) '$GPIO_LABEL' at $GPIO_SYSFS"
}
if setup_gpio_sim; then
  # The line-reopen test asks for the chip to go away and come back by creating $GREQ: this
  # loop sets gpio-sim's live to 0, waits 1.5 s, sets it to 1 and removes the file.
  GREQ=/tmp/hil-gpio-unplug
  rm -f "$R$GREQ" /tmp/hil-gpio-done
  (
    while [ ! -e "$R$GREQ" ]; do sleep 0.1; [ -e /tmp/hil-gpio-done ] && exit 0; done
    echo 0 >$C/live && step "gpio-sim chip removed" || step "gpio-sim live=0 failed"
    sleep 1.5
    echo 1 >$C/live && step "gpio-sim chip back: $(cat $C/bank0/chip_name)" || step "gpio-sim live=1 failed"
    rm -f "$R$GREQ"
  ) &
  gwatcher=$!
  inroot env LUMASLAM_HIL_GPIO_SYSFS="$GPIO_SYSFS" LUMASLAM_HIL_GPIO_LABEL=$GPIO_LABEL \
    LUMASLAM_HIL_GPIO_UNPLUG_REQUEST=$GREQ \
    "$BUILD/tests/hil/hil_gpio_test" --gtest_output="xml:$OUT/hil_gpio_test.xml"
  check hil_gpio_test $?
  touch /tmp/hil-gpio-done
  wait $gwatcher 2>/dev/null
  GPIO_SYSFS=/sys/devices/platform/$(cat $C/dev_name)/$(cat $C/bank0/chip_name)
elif [ -f $X/gpio-sim.ko ]; then
  check "gpio-sim set-up" 1
fi

# libcamera on vimc (built by scripts/hil.sh). libcamera finds media devices through udev:
# systemd-udevd runs in the root (SYSTEMD_IGNORE_CHROOT: it refuses a chroot otherwise).
setup_vimc() {
  [ -f $X/vimc.ko ] || { step "SKIP libcamera: no vimc.ko for this kernel (scripts/hil.sh log)"; return 1; }
  for m in videobuf2-vmalloc videobuf2-v4l2 v4l2-tpg; do modprobe $m; done
  insmod $X/vimc.ko || return 1
  inroot env SYSTEMD_IGNORE_CHROOT=1 /lib/systemd/systemd-udevd --daemon || return 1
  inroot env SYSTEMD_IGNORE_CHROOT=1 udevadm trigger &&
    inroot env SYSTEMD_IGNORE_CHROOT=1 udevadm settle --timeout=60 || return 1
  step "vimc + udevd: $(ls /dev/media* /dev/video* 2>&1 | tr '\n' ' ')"
  VIMC_UP=1
}
VIMC_UP=""
if setup_vimc; then
  inroot env LUMASLAM_HIL_LIBCAMERA=1 LIBCAMERA_LOG_LEVELS="${HIL_LIBCAMERA_LOG:-*:WARN}" \
    "$BUILD/tests/hil/hil_libcamera_test" --gtest_output="xml:$OUT/hil_libcamera_test.xml"
  check hil_libcamera_test $?
elif [ -f $X/vimc.ko ]; then
  check "vimc + udevd set-up" 1
fi

# The command-line tools on the device.
LUMASLAM=$BUILD/src/app/lumaslam
inroot "$LUMASLAM" probe --source v4l2:/dev/video0 --size 640x480 --frames 5 >"$R$OUT/probe.txt" 2>&1
st=$?
grep -q "^capture: " "$R$OUT/probe.txt" && [ "$(grep -c '^  [0-9]' "$R$OUT/probe.txt")" -ge 5 ] || st=1
check "lumaslam probe" $st

# lumaslam run on the camera for a few seconds, stopped by SIGTERM as systemd would: exit 0 and
# complete outputs.
RUN_OUT=$OUT/run
# With gpio-sim: the run also drives the trigger line (tests/hil/vivid/trigger.yaml).
cp "$R$SRC/tests/hil/vivid/run.yaml" "$R$OUT/run.yaml"
[ -n "$GPIO_SYSFS" ] && cat "$R$SRC/tests/hil/vivid/trigger.yaml" >>"$R$OUT/run.yaml"
# Not through inroot(): a backgrounded function is a subshell, and SIGTERM must reach lumaslam.
chroot "$R" /.hil/busybox env -i PATH=/usr/bin:/bin HOME=/tmp "$LUMASLAM" run --source v4l2:/dev/video0 --camera "$SRC/tests/hil/vivid/camera.txt" \
  --config "$OUT/run.yaml" --photometric online --out "$RUN_OUT" --quiet \
  >"$R$OUT/run.log" 2>&1 &
pid=$!
# Start-up (9p page-ins under emulation) takes seconds: count from the first frame's stream.
i=0; while ! grep -q ": streaming " "$R$OUT/run.log" 2>/dev/null && [ $i -lt 600 ]; do sleep 0.1; i=$((i + 1)); done
sleep "${HIL_RUN_SECONDS:-6}"
kill -TERM $pid
wait $pid
st=$?
[ $st -eq 0 ] || step "run: exit status $st"
for f in stats.json trajectory.txt keyframes.txt map.ply; do
  [ -f "$R$RUN_OUT/$f" ] || { step "run: $f missing"; st=1; }
done
tr -d ' \n' <"$R$RUN_OUT/stats.json" >/tmp/stats.min 2>/dev/null
grep -q '"stopped_by_signal":15' /tmp/stats.min || { step "run: not stopped by SIGTERM"; st=1; }
frames=$(sed -n 's/.*"frames":{[^}]*"in":\([0-9]*\).*/\1/p' /tmp/stats.min)
[ "${frames:-0}" -ge 25 ] || { step "run: only ${frames:-0} frames in"; st=1; }
grep -q '"driver":{[^}]*"frames":' /tmp/stats.min || { step "run: no driver stats"; st=1; }
grep -q '"controls":"request"' /tmp/stats.min || { step "run: not in request mode"; st=1; }
grep -q '"source_thread":0' /tmp/stats.min || { step "run: the camera thread allocated after warm-up"; st=1; }
if [ -n "$GPIO_SYSFS" ]; then
  pulses=$(sed -n 's/.*"trigger":{[^}]*"pulses":\([0-9]*\).*/\1/p' /tmp/stats.min)
  matched=$(sed -n 's/.*"trigger":{[^}]*"matched":\([0-9]*\).*/\1/p' /tmp/stats.min)
  [ "${pulses:-0}" -ge 25 ] && [ "${matched:-0}" -ge 10 ] || { step "run: trigger pulses ${pulses:-none}, matched ${matched:-none}"; st=1; }
  grep -q '"gpio_thread_allocations":0' /tmp/stats.min || { step "run: the trigger thread allocated after warm-up"; st=1; }
  step "run: trigger ${pulses:-0} pulses, ${matched:-0} frames matched, $(sed -n 's/.*"trigger":{[^}]*"residual_mean_us":\([-0-9.e]*\).*/\1/p' /tmp/stats.min) us mean residual"
fi
step "run: ${frames:-0} frames in $(cat "$R$OUT/run.log" | tail -1)"
check "lumaslam run --source v4l2 (SIGTERM ${HIL_RUN_SECONDS:-6} s after streaming started)" $st

# libcamera through the command line: probe, and a short run (vimc gives no exposure: the frames
# say so, and the run goes on with the exposure unknown).
if [ -n "$VIMC_UP" ]; then
  inroot "$LUMASLAM" probe --source libcamera:0 --size 636x480 --frames 5 >"$R$OUT/probe-libcamera.txt" 2>&1
  st=$?
  grep -q "^  0: platform/vimc" "$R$OUT/probe-libcamera.txt" && grep -q "^capture: .* BGR888 636x480" "$R$OUT/probe-libcamera.txt" &&
    [ "$(grep -c ' exposure-unknown' "$R$OUT/probe-libcamera.txt")" -ge 5 ] || st=1
  check "lumaslam probe --source libcamera:0" $st
  LRUN=$OUT/run-libcamera
  printf 'threads:\n  lock_memory: false\n' >"$R$OUT/run-libcamera.yaml"
  chroot "$R" /.hil/busybox env -i PATH=/usr/bin:/bin HOME=/tmp "$LUMASLAM" run --source libcamera:0 \
    --camera "$SRC/tests/hil/vimc/camera.txt" --config "$OUT/run-libcamera.yaml" --photometric off \
    --out "$LRUN" --quiet >"$R$OUT/run-libcamera.log" 2>&1 &
  pid=$!
  i=0; while ! grep -q ": streaming " "$R$OUT/run-libcamera.log" 2>/dev/null && [ $i -lt 600 ]; do sleep 0.1; i=$((i + 1)); done
  sleep 4
  kill -TERM $pid
  wait $pid
  st=$?
  tr -d ' \n' <"$R$LRUN/stats.json" >/tmp/lstats.min 2>/dev/null
  lframes=$(sed -n 's/.*"frames":{[^}]*"in":\([0-9]*\).*/\1/p' /tmp/lstats.min)
  [ "${lframes:-0}" -ge 10 ] || { step "run-libcamera: only ${lframes:-0} frames in"; st=1; }
  grep -q '"format":"libcamera"' /tmp/lstats.min && grep -q '"exposure_unknown":[1-9]' /tmp/lstats.min ||
    { step "run-libcamera: stats.json lacks the libcamera source or its counters"; st=1; }
  step "run-libcamera: ${lframes:-0} frames in, $(tail -1 "$R$OUT/run-libcamera.log")"
  check "lumaslam run --source libcamera:0 (SIGTERM 4 s after streaming started)" $st
fi

step "done: $fails failed"
[ $fails -eq 0 ]
