#!/bin/busybox sh
# Runs inside the HIL VM (tests/hil/init.sh), outside the target root $R: busybox's modprobe
# loads the kernel's modules; the project's binaries run in $R (chroot) at their own paths.
# Exit status: 0 when every step passed. Results and logs go to $OUT (BUILD/hil-ARCH).
set -u
inroot() { chroot "$R" /usr/bin/env -i PATH=/usr/bin:/bin HOME=/tmp "$@"; }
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
inroot env LUMASLAM_HIL_VIDEO=/dev/video0 LUMASLAM_HIL_REPLUG_REQUEST=$REQ \
  "$BUILD/tests/hil/hil_v4l2_test" --gtest_output="xml:$OUT/hil_v4l2_test.xml"
check hil_v4l2_test $?
touch /tmp/hil-tests-done
wait $watcher 2>/dev/null

step "done: $fails failed"
[ $fails -eq 0 ]
