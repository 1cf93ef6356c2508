#!/usr/bin/env bash
# Packaging and deployment checks (issue 4; docs/DEPLOYMENT.md), as CI runs them:
#   1. tools (scripts/deps.sh, scripts/deps.sh --deploy)
#   2. the units: `systemd-analyze verify` (any message fails), the two units kept in step,
#      `systemd-analyze security --offline` exposure score (fails above $LUMASLAM_SECURITY_MAX)
#   3. amd64 .deb: release build of the lumaslam target, cpack, dpkg-deb, lintian (fails on
#      errors and warnings; overrides in packaging/debian/lintian-overrides)
#   4. install test in a fresh Debian 12 root (debootstrap minbase, cached in ~/.cache/lumaslam,
#      used through an overlay so it stays fresh): apt installs the .deb with its Depends from the
#      mirror; every path the units reference exists; systemd-analyze verify on the installed
#      units; the service user and groups; lumaslam runs as the unit runs it (user lumaslam, no
#      capabilities, umask 0027, read-only root, no network, W^X) with each shipped config; then
#      the shipped units under a real systemd (systemd-nspawn --boot of that root): READY,
#      STATUS, watchdog pings, sandbox applied, SIGTERM drain, restart policy and start limit;
#      conffiles kept on reinstall; remove and purge
#   5. maintainer scripts against a running systemd (a fake systemctl/udevadm/systemd-sysusers
#      and /run/systemd/system in a private mount namespace) and with DPKG_ROOT
#   6. arm64 .deb from build/aarch64 (scripts/cross.sh builds it): cpack, Architecture arm64,
#      same files as amd64, the packaged binary runs under qemu-aarch64, Depends cover its
#      libraries (packaging/debian/depends.cross), lintian
# Options: --no-arm64 (skip 6), --no-root (skip 4), --jobs N (build jobs, default 2),
#          --build-dir DIR (amd64 build tree; default build/deb-amd64, Release, only the lumaslam
#          target is built). Needs root (chroot, mounts) and the Debian mirror (step 4).
# Prints the wall time of every step.
set -euo pipefail
cd "$(dirname "$0")/.."
src=$PWD

die() { echo "lumaslam: deploy_check: $*" >&2; exit 1; }
ok() { echo "ok: $*"; }

units=(lumaslam.service lumaslam@.service)
version=$(sed -n 's/^project(lumaslam VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)
deb_release=$(sed -n 's/^set(LUMASLAM_DEB_RELEASE \([0-9]*\))/\1/p' cmake/Packaging.cmake)
[[ -n "$version" && -n "$deb_release" ]] || die "cannot read the version from CMakeLists.txt / cmake/Packaging.cmake"
deb_version=$version-$deb_release

# The paths the units and the package promise (checked in the install test and against the
# package contents).
expected_files=(
  /usr/bin/lumaslam
  /etc/lumaslam/default.yaml /etc/lumaslam/camera-example.yaml /etc/lumaslam/camera-example.txt
  /etc/lumaslam/board-4core.yaml
  /lib/systemd/system/lumaslam.service /lib/systemd/system/lumaslam@.service
  /usr/lib/sysusers.d/lumaslam.conf /lib/udev/rules.d/60-lumaslam-gpio.rules
  /usr/share/doc/lumaslam/copyright /usr/share/doc/lumaslam/changelog.Debian.gz
  /usr/share/doc/lumaslam/README.md /usr/share/doc/lumaslam/DEPLOYMENT.md
  /usr/share/doc/lumaslam/ARCHITECTURE.md
  /usr/share/doc/lumaslam/examples/cpu-affinity.conf.example
  /usr/share/doc/lumaslam/examples/realtime-capabilities.conf.example
  /usr/share/lintian/overrides/lumaslam
)

# verify_units ROOT UNIT...: systemd-analyze verify inside ROOT; any message is a failure
# (unknown keys and bad values are only warnings, exit status 0).
verify_units() {
  local root=$1; shift
  local out rc=0
  out=$(systemd-analyze verify --man=no --generators=no --root="$root" "$@" 2>&1) || rc=$?
  if [[ $rc -ne 0 || -n "$out" ]]; then
    printf '%s\n' "$out" >&2
    die "systemd-analyze verify --root=$root $* failed (exit $rc, output above)"
  fi
}

# ---- the install test, run inside a private mount namespace (step 4) -----------------------------
# install_test ROOTFS ARCHIVES WORK VERSION DEB_VERSION
install_test() {
  local rootfs=$1 archives=$2 work=$3 version=$4 deb_version=$5
  local m=$work/root t0
  mkdir -p "$work/root-upper" "$work/root-work" "$m"
  mount -t overlay overlay -o "lowerdir=$rootfs,upperdir=$work/root-upper,workdir=$work/root-work" "$m"
  mount -t proc proc "$m/proc"
  mount --bind "$archives" "$m/var/cache/apt/archives"
  cp /etc/resolv.conf "$m/etc/resolv.conf"
  cp "$work/lumaslam.deb" "$m/tmp/lumaslam.deb"
  in_root() { chroot "$m" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 \
                DEBIAN_FRONTEND=noninteractive "$@"; }
  # A throw-away root: dpkg need not fsync every file (half the install time).
  echo 'force-unsafe-io' >"$m/etc/dpkg/dpkg.cfg.d/lumaslam-test-unsafe-io"
  # as_unit DIR CMD...: as lumaslam.service runs it: User=/Group=lumaslam with its groups, no
  # capabilities, NoNewPrivileges, UMask=0027, WorkingDirectory=DIR.
  # shellcheck disable=SC2016  # $1 and $@ belong to the inner sh
  # Also PrivateNetwork= (an empty network namespace) and MemoryDenyWriteExecute= (the kernel's
  # PR_SET_MDWE, inherited across exec, where the kernel has it: Linux >= 6.3).
  # AS_UNIT_CAPS=1: with the capability drop-in (ambient CAP_SYS_NICE CAP_IPC_LOCK);
  # AS_UNIT_LIMITS=1: with the unit's LimitRTPRIO=49 LimitMEMLOCK=infinity.
  as_unit() { local dir=$1; shift
    local caps=(--inh-caps=-all --bounding-set=-all) limits=()
    # shellcheck disable=SC2054  # setpriv's capability lists are comma-separated
    [[ "${AS_UNIT_CAPS:-0}" == 1 ]] && caps=(--inh-caps=-all,+sys_nice,+ipc_lock
      --ambient-caps=+sys_nice,+ipc_lock --bounding-set=-all,+sys_nice,+ipc_lock)
    [[ "${AS_UNIT_LIMITS:-0}" == 1 ]] && limits=(prlimit --rtprio=49 --memlock=unlimited)
    "${limits[@]}" unshare --net -- "${mdwe[@]}" chroot "$m" /usr/bin/env -i PATH=/usr/bin:/bin LANG=C.UTF-8 \
      setpriv --reuid=lumaslam --regid=lumaslam --init-groups "${caps[@]}" --no-new-privs \
      sh -c 'umask 0027 && cd "$1" && shift && exec "$@"' sh "$dir" "$@"; }
  local mdwe=()
  local mdwe_py='import ctypes, os, sys
libc = ctypes.CDLL(None, use_errno=True)
if libc.prctl(65, 1, 0, 0, 0) != 0:  # PR_SET_MDWE, PR_MDWE_REFUSE_EXEC_GAIN
    sys.exit("PR_SET_MDWE: errno %d" % ctypes.get_errno())
os.execvp(sys.argv[1], sys.argv[1:])'
  local py=/usr/bin/python3
  [[ -x $py ]] || py=python3
  if "$py" -c "$mdwe_py" true 2>/dev/null; then
    mdwe=("$py" -c "$mdwe_py")
    # Negative control: a writable and executable mapping must be refused.
    if "${mdwe[@]}" "$py" -c 'import mmap; mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)' 2>/dev/null; then
      die "PR_SET_MDWE set, yet a W+X mapping was allowed: the MemoryDenyWriteExecute check is blind"
    fi
  fi
  lap() { echo "  ($(( $(date +%s) - t0 )) s)"; t0=$(date +%s); }
  t0=$(date +%s)

  echo "apt-get install ./lumaslam.deb in the fresh root (Depends from the mirror)"
  in_root apt-get -qq update >"$work/apt-update.log" 2>&1 ||
    { tail "$work/apt-update.log" >&2; die "apt-get update in the test root failed (network?)"; }
  in_root apt-get install -y -q --no-install-recommends /tmp/lumaslam.deb >"$work/apt-install.log" 2>&1 ||
    { tail -30 "$work/apt-install.log" >&2; die "apt-get install of the .deb failed in the fresh root"; }
  grep -E '^(Setting up lumaslam|Creating (user|group))' "$work/apt-install.log" || true
  echo "  $(grep -c '^Setting up' "$work/apt-install.log") packages set up"; lap
  # shellcheck disable=SC2016  # dpkg-query's format, not the shell's
  [[ "$(in_root dpkg-query -W -f='${Status} ${Version}' lumaslam)" == "install ok installed $deb_version" ]] ||
    die "lumaslam $deb_version is not installed"
  in_root lumaslam --help >/dev/null || die "lumaslam --help fails in the fresh root (missing Depends?)"
  [[ "$(in_root lumaslam --version)" == "$version" ]] || die "lumaslam --version is not $version"
  ok "installed; lumaslam --help and --version run with only its declared Depends"

  local f
  for f in "${expected_files[@]}"; do [[ -e "$m$f" ]] || die "installed root lacks $f"; done
  ok "${#expected_files[@]} expected paths installed"
  # Every path the installed units name exists; their users and groups exist.
  local u exec_bin conf doc grp
  for u in lumaslam.service lumaslam@.service; do
    exec_bin=$(sed -n 's/^ExecStart=\([^ ]*\).*/\1/p' "$m/lib/systemd/system/$u")
    [[ -x "$m$exec_bin" ]] || die "$u: ExecStart binary $exec_bin not installed"
    conf=$(sed -n 's/^ExecStart=.*--config \([^ ]*\).*/\1/p' "$m/lib/systemd/system/$u")
    for inst in default camera-example board-4core; do
      [[ -f "$m${conf//%i/$inst}" ]] || die "$u: config ${conf//%i/$inst} not installed"
      [[ "$u" == *@* ]] || break
    done
    doc=$(sed -n 's/^Documentation=file://p' "$m/lib/systemd/system/$u")
    [[ -f "$m$doc" ]] || die "$u: Documentation $doc not installed"
    in_root getent passwd "$(sed -n 's/^User=//p' "$m/lib/systemd/system/$u")" >/dev/null || die "$u: no User"
    # shellcheck disable=SC2013  # one group a word
    for grp in $(sed -n 's/^Group=//p; s/^SupplementaryGroups=//p' "$m/lib/systemd/system/$u"); do
      in_root getent group "$grp" >/dev/null || die "$u: group $grp does not exist after install"
      [[ " $(in_root id -nG lumaslam) " == *" $grp "* ]] || die "lumaslam is not in group $grp"
    done
    ok "$u: $exec_bin, ${conf}, $doc, user lumaslam ($(in_root id -nG lumaslam | tr ' ' ','))"
  done
  verify_units "$m" lumaslam.service lumaslam@camera-example.service
  ok "systemd-analyze verify on the installed units (real binary, the root's systemd)"
  lap

  echo "lumaslam run as the unit runs it (user lumaslam, no capabilities, umask 0027, sandbox)"
  if [[ ${#mdwe[@]} -gt 0 ]]; then
    echo "  with PR_SET_MDWE (MemoryDenyWriteExecute; a W+X mapping is refused) and no network"
  else
    echo "  no network; not tested: MemoryDenyWriteExecute (this kernel has no PR_SET_MDWE)"
  fi
  # The unit's file system, approximated: the whole root read-only (ProtectSystem=strict), a
  # private /tmp (PrivateTmp=), /var/lib/lumaslam the only writable directory (StateDirectory=),
  # /proc with this process's entries only (ProtectProc=invisible, ProcSubset=pid).
  local uid gid state=$work/state
  uid=$(in_root id -u lumaslam) gid=$(in_root id -g lumaslam)
  mkdir -p "$state" "$m/var/lib/lumaslam"
  mount --bind "$m" "$m"
  mount -o remount,bind,ro "$m"
  mount -t proc -o subset=pid,hidepid=invisible proc "$m/proc"
  mount -t tmpfs -o mode=1777 tmpfs "$m/tmp"
  mount --bind "$state" "$m/var/lib/lumaslam"
  state_dir() { install -d -o "$uid" -g "$gid" -m 0750 "$state/$1"; }
  touch "$m/etc/lumaslam/x" 2>/dev/null && die "the sandbox root is writable"
  as_unit /tmp lumaslam sim --preset autoexp --frames 30 --width 320 --height 240 --response builtin \
    --out /tmp/seq -q || die "lumaslam sim as user lumaslam failed"
  local inst rc stats
  for inst in default camera-example board-4core; do
    state_dir "$inst"
    as_unit "/var/lib/lumaslam/$inst" lumaslam run --config "/etc/lumaslam/$inst.yaml" \
      --source dataset:/tmp/seq --out "/var/lib/lumaslam/$inst" --quiet 2>"$work/run-$inst.log" ||
      { cat "$work/run-$inst.log" >&2; die "run --config /etc/lumaslam/$inst.yaml as the unit failed"; }
    stats=$state/$inst/stats.json
    grep -q '"in": 30' "$stats" || die "$stats: not 30 frames in"
    # Numeric ids: the host's names for the root's uids differ.
    [[ "$(stat -c '%u:%g %a' "$stats")" == "$uid:$gid 640" ]] ||
      die "$stats is $(stat -c '%u:%g %a' "$stats"), expected lumaslam:lumaslam 640 (UMask=0027)"
    ok "$inst.yaml: 30 frames, stats.json lumaslam:lumaslam 640; $(grep -c 'warning' "$work/run-$inst.log") warnings (scheduling fallbacks: no RT budget here)"
  done
  # Real time as the units grant it: LimitRTPRIO=49 + LimitMEMLOCK=infinity (the shipped units),
  # and the capability drop-in (realtime-capabilities.conf.example). Every thread must get
  # SCHED_FIFO and mlockall must succeed.
  # The pipeline's threads: source, photometric, tracking (ORB front end), tracking (odometry) and
  # mapping (SCHED_OTHER as configured: throughput, not latency): each must get what it asks for.
  rt_check() { # rt_check NAME STATS
    local n all; n=$(grep -c '"fell_back": false' "$2" || true); all=$(grep -c '"fell_back"' "$2" || true)
    if [[ $n -ne $all || $n -lt 4 ]] || ! grep -q '"locked": true' "$2"; then
      grep -E '"name"|"reason"|"locked"' "$2" >&2
      die "$1: not every thread got SCHED_FIFO + mlockall ($n of $all, 4 expected; $2)"
    fi
    ok "$1: $n threads as configured (real-time ones SCHED_FIFO, the mapping SCHED_OTHER), memory locked"
  }
  state_dir rt
  if prlimit --rtprio=49 --memlock=unlimited true 2>/dev/null; then
    AS_UNIT_LIMITS=1 as_unit /var/lib/lumaslam/rt lumaslam run --source dataset:/tmp/seq \
      --out /var/lib/lumaslam/rt/limits --quiet 2>"$work/run-rt-limits.log" ||
      { cat "$work/run-rt-limits.log" >&2; die "run with the unit's limits failed"; }
    rt_check "LimitRTPRIO=49 LimitMEMLOCK=infinity, no capabilities" "$state/rt/limits/stats.json"
  else
    echo "not tested here: LimitRTPRIO=49/LimitMEMLOCK=infinity (this root cannot raise hard limits:" \
         "no CAP_SYS_RESOURCE; RLIMIT_RTPRIO hard $(ulimit -Hr), RLIMIT_MEMLOCK hard $(ulimit -Hl) KiB)"
  fi
  AS_UNIT_CAPS=1 as_unit /var/lib/lumaslam/rt lumaslam run --source dataset:/tmp/seq \
    --out /var/lib/lumaslam/rt/caps --quiet 2>"$work/run-rt-caps.log" ||
    { cat "$work/run-rt-caps.log" >&2; die "run with ambient CAP_SYS_NICE CAP_IPC_LOCK failed"; }
  rt_check "AmbientCapabilities=CAP_SYS_NICE CAP_IPC_LOCK (drop-in)" "$state/rt/caps/stats.json"
  # Without --source: camera-example names a camera (device error 4, retried by Restart=); the
  # default config names none (config error 2, which RestartPreventExitStatus= does not retry).
  rc=0; as_unit /var/lib/lumaslam/camera-example lumaslam run --config /etc/lumaslam/camera-example.yaml \
    --out /var/lib/lumaslam/camera-example --quiet 2>"$work/run-camera.log" || rc=$?
  [[ $rc -eq 4 ]] || { cat "$work/run-camera.log" >&2; die "camera-example.yaml without --source: exit $rc, expected 4 (device error)"; }
  ok "camera-example.yaml alone: exit 4 ($(head -1 "$work/run-camera.log" | cut -c1-90))"
  rc=0; as_unit /var/lib/lumaslam/default lumaslam run --config /etc/lumaslam/default.yaml \
    --out /var/lib/lumaslam/default --quiet 2>"$work/run-nosource.log" || rc=$?
  [[ $rc -eq 2 ]] || { cat "$work/run-nosource.log" >&2; die "default.yaml without --source: exit $rc, expected 2"; }
  ok "default.yaml alone: exit 2, not restarted ($(head -1 "$work/run-nosource.log" | cut -c1-80))"
  umount "$m/var/lib/lumaslam" "$m/tmp" "$m/proc"
  umount "$m"
  # What the service wrote, for purge to remove.
  cp -a "$state/default" "$m/var/lib/lumaslam/"
  lap

  echo "the units under a real systemd: systemd-nspawn --boot of the installed root"
  # systemd 252 as PID 1 of a container of the test root starts the shipped units: Type=notify
  # READY/STATUS, the watchdog pings, the sandbox as applied (capabilities, no_new_privs,
  # seccomp, namespaces), SIGTERM drain, the restart policy and start limit. A test unit in the
  # root runs the checks below and powers the container off.
  local sd_limits=1
  # Where the host's root cannot raise hard limits (no CAP_SYS_RESOURCE), neither can the
  # container's systemd: it then clamps LimitRTPRIO=/LimitMEMLOCK= to what it may set and starts
  # the unit anyway, so the threads fall back; real time is then checked only through the
  # capability drop-in.
  prlimit --rtprio=49 --memlock=unlimited true 2>/dev/null || sd_limits=0
  cat >"$m/root/lumaslam-systemd-test.sh" <<'EOF'
#!/bin/sh
# Run by lumaslam-systemd-test.service inside systemd-nspawn (scripts/deploy_check.sh).
exec >/root/lumaslam-systemd-test.log 2>&1
. /root/lumaslam-systemd-test.env
t() { d=$1; shift; if "$@"; then echo "PASS: $d"; else echo "FAIL: $d"; fi; }
p() { systemctl show -p "$2" --value "$1"; }
rt_ok() { n=$(grep -c '"fell_back": false' "$1"); [ "$n" -ge 4 ] && [ "$n" -eq "$(grep -c '"fell_back"' "$1")" ] && grep -q '"locked": true' "$1"; }

lumaslam sim --preset autoexp --frames 600 --width 320 --height 240 --response builtin --out /srv/seq -q
printf 'source: dataset:/srv/seq\nplayer:\n  realtime: true\n' >/etc/lumaslam/seq.yaml
cp /etc/lumaslam/seq.yaml /etc/lumaslam/seqcaps.yaml
mkdir -p /run/systemd/system/lumaslam@seqcaps.service.d /run/systemd/system/lumaslam@camera-example.service.d
cp /usr/share/doc/lumaslam/examples/realtime-capabilities.conf.example \
   /run/systemd/system/lumaslam@seqcaps.service.d/realtime-capabilities.conf
# Test only: 1 s instead of 5 s between restarts, so the start limit is reached in seconds.
printf '[Service]\nRestartSec=1s\n' >/run/systemd/system/lumaslam@camera-example.service.d/fast.conf
systemctl daemon-reload

u=lumaslam@seq.service
t "start returns once READY=1 arrived (Type=notify)" systemctl start $u
t "running" [ "$(p $u ActiveState)/$(p $u SubState)" = active/running ]
st=$(p $u StatusText)
t "STATUS= '$st'" [ "${st#running: }" != "$st" ]
t "WatchdogSec=10s handed to the service" [ "$(p $u WatchdogUSec)" = 10s ]
pid=$(p $u MainPID)
t "no capabilities (CapEff 0)" grep -q '^CapEff:[[:space:]]*0000000000000000$' /proc/$pid/status
t "NoNewPrivileges" grep -q '^NoNewPrivs:[[:space:]]*1$' /proc/$pid/status
t "seccomp filter (SystemCallFilter=...)" grep -q '^Seccomp:[[:space:]]*2$' /proc/$pid/status
t "own network namespace (PrivateNetwork=)" [ "$(readlink /proc/$pid/ns/net)" != "$(readlink /proc/1/ns/net)" ]
t "own mount namespace (ProtectSystem=, PrivateTmp=)" [ "$(readlink /proc/$pid/ns/mnt)" != "$(readlink /proc/1/ns/mnt)" ]
t "runs as lumaslam" [ "$(stat -c %U /proc/$pid)" = lumaslam ]
w1=$(p $u WatchdogTimestampMonotonic)
sleep 6
w2=$(p $u WatchdogTimestampMonotonic)
t "WATCHDOG=1 pings arrive ($w1 -> $w2 us)" [ "$w2" -gt "$w1" ]
st=$(p $u StatusText)
t "STATUS= updated: '$st'" [ "${st%frames*}" != "$st" ]
t "stop (SIGTERM) succeeds" systemctl stop $u
t "stopped cleanly: Result=$(p $u Result), exit $(p $u ExecMainStatus)" [ "$(p $u Result)/$(p $u ExecMainStatus)" = success/0 ]
t "stats.json written after SIGTERM" grep -q '"stopped_by_signal": 15' /var/lib/lumaslam/seq/stats.json
t "stats.json lumaslam 640 (UMask=0027)" [ "$(stat -c '%U %a' /var/lib/lumaslam/seq/stats.json)" = "lumaslam 640" ]
t "journal: drained and wrote outputs" sh -c "journalctl -u $u -o cat | grep -q 'stopped by signal 15; outputs written'"
t "state directory /var/lib/lumaslam/seq lumaslam 750" [ "$(stat -c '%U %a' /var/lib/lumaslam/seq)" = "lumaslam 750" ]
if [ "$SD_LIMITS" = 1 ]; then
  t "LimitRTPRIO=49 LimitMEMLOCK=infinity: every thread SCHED_FIFO, memory locked" rt_ok /var/lib/lumaslam/seq/stats.json
fi

u=lumaslam@seqcaps.service
systemctl start $u && sleep 2 && systemctl stop $u
t "capability drop-in: every thread SCHED_FIFO, memory locked" rt_ok /var/lib/lumaslam/seqcaps/stats.json
t "capability drop-in: only CAP_SYS_NICE CAP_IPC_LOCK" [ "$(p $u CapabilityBoundingSet)" = "cap_ipc_lock cap_sys_nice" ]

u=lumaslam.service
t "default.yaml without source: start fails" sh -c "! systemctl start $u"
sleep 3
t "exit 2, failed, not restarted (RestartPreventExitStatus=2): $(p $u ActiveState), exit $(p $u ExecMainStatus), $(p $u NRestarts) restarts" \
  [ "$(p $u ActiveState)/$(p $u ExecMainStatus)/$(p $u NRestarts)" = failed/2/0 ]

u=lumaslam@camera-example.service
limit_hit() { journalctl -u $u -o cat | grep -q 'Start request repeated too quickly'; }
wait_limit() { i=0; while ! limit_hit && [ $i -lt 40 ]; do sleep 1; i=$((i + 1)); done; limit_hit; }
systemctl start $u
t "camera exit 4: restarted (Restart=on-failure) until the start limit" wait_limit
t "NRestarts=$(p $u NRestarts): 5 starts ran, the next restart was refused (StartLimitBurst=5)" [ "$(p $u NRestarts)" -eq 5 ]
sleep 3
t "then failed for good: $(p $u ActiveState), exit $(p $u ExecMainStatus)" [ "$(p $u ActiveState)/$(p $u ExecMainStatus)" = failed/4 ]

echo "--- journal"
journalctl -o short-monotonic --no-pager -u 'lumaslam*' | tail -60
echo "DONE"
systemctl poweroff || kill -s RTMIN+4 1
EOF
  chmod 755 "$m/root/lumaslam-systemd-test.sh"
  echo "SD_LIMITS=$sd_limits" >"$m/root/lumaslam-systemd-test.env"
  cat >"$m/etc/systemd/system/lumaslam-systemd-test.service" <<'EOF'
[Unit]
Description=deploy_check.sh: lumaslam units under systemd
After=multi-user.target
[Service]
ExecStart=/root/lumaslam-systemd-test.sh
[Install]
WantedBy=multi-user.target
EOF
  mkdir -p "$m/etc/systemd/system/multi-user.target.wants"
  ln -sf /etc/systemd/system/lumaslam-systemd-test.service "$m/etc/systemd/system/multi-user.target.wants/"
  # nspawn's scratch state goes to a tmpfs of this namespace, not the host's /run.
  mkdir -p /run/systemd/nspawn
  mount -t tmpfs tmpfs /run/systemd/nspawn
  umount "$m/proc" "$m/var/cache/apt/archives"
  rc=0
  timeout 240 systemd-nspawn -D "$m" --register=no --keep-unit --console=pipe -q \
    --capability=CAP_IPC_LOCK,CAP_NET_ADMIN --boot </dev/null >"$work/nspawn.log" 2>&1 || rc=$?
  mount -t proc proc "$m/proc"
  mount --bind "$archives" "$m/var/cache/apt/archives"
  local log=$m/root/lumaslam-systemd-test.log
  [[ -f "$log" ]] || { cat "$work/nspawn.log" >&2; die "systemd-nspawn (exit $rc): the test unit did not run"; }
  cp "$log" "$work/systemd-test.log"
  grep -E '^(PASS|FAIL): ' "$log" | sed 's/^PASS/ok/'
  [[ "$sd_limits" == 1 ]] ||
    echo "  not tested here: SCHED_FIFO/mlockall through LimitRTPRIO=49/LimitMEMLOCK=infinity (systemd could not raise the hard limits: no CAP_SYS_RESOURCE)"
  if grep -q '^FAIL: ' "$log" || ! grep -qx DONE "$log"; then
    sed -n '/^--- journal/,$p' "$log" >&2
    die "the units under systemd: failures above (nspawn exit $rc; $work/systemd-test.log)"
  fi
  rm -f "$m/etc/systemd/system/multi-user.target.wants/lumaslam-systemd-test.service" \
        "$m/etc/systemd/system/lumaslam-systemd-test.service" "$m"/etc/lumaslam/seq*.yaml
  lap

  echo "reinstall keeps a changed conffile; remove; purge"
  echo "# changed on the board" >>"$m/etc/lumaslam/default.yaml"
  in_root apt-get install -y -q --reinstall /tmp/lumaslam.deb >"$work/apt-reinstall.log" 2>&1 ||
    { tail -20 "$work/apt-reinstall.log" >&2; die "reinstall failed"; }
  grep -q '^# changed on the board' "$m/etc/lumaslam/default.yaml" || die "reinstall replaced a changed conffile"
  ok "reinstall (postinst configure $deb_version): the changed /etc/lumaslam/default.yaml is kept"
  in_root apt-get remove -y -q lumaslam >"$work/apt-remove.log" 2>&1 || { tail "$work/apt-remove.log" >&2; die "remove failed"; }
  [[ ! -e "$m/usr/bin/lumaslam" && ! -e "$m/lib/systemd/system/lumaslam@.service" ]] || die "remove left files"
  [[ -f "$m/etc/lumaslam/default.yaml" ]] || die "remove deleted the conffiles"
  # shellcheck disable=SC2016
  ok "remove: binary and units gone, conffiles kept ($(in_root dpkg-query -W -f='${Status}' lumaslam))"
  in_root dpkg --purge lumaslam >"$work/dpkg-purge.log" 2>&1 || { cat "$work/dpkg-purge.log" >&2; die "purge failed"; }
  [[ ! -e "$m/etc/lumaslam" && ! -e "$m/var/lib/lumaslam" ]] || die "purge left /etc/lumaslam or /var/lib/lumaslam"
  in_root getent passwd lumaslam >/dev/null || die "purge removed the system user (Debian keeps it)"
  ok "purge: /etc/lumaslam and /var/lib/lumaslam gone, the system user kept"
  lap
}

if [[ "${1:-}" == --install-test-in-namespace ]]; then
  shift
  install_test "$@"
  exit 0
fi

arm64=1 root_test=1 jobs=2 build=build/deb-amd64
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-arm64) arm64=0 ;;
    --no-root) root_test=0 ;;
    --jobs) jobs=${2:?--jobs needs a number}; shift ;;
    --build-dir) build=${2:?--build-dir needs a directory}; shift ;;
    *) echo "usage: $0 [--no-arm64] [--no-root] [--jobs N] [--build-dir DIR]" >&2; exit 2 ;;
  esac
  shift
done

[[ $(id -u) -eq 0 ]] || die "needs root (chroot, mount namespaces, dpkg in a test root)"

export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
export CCACHE_MAXSIZE="${CCACHE_MAXSIZE:-5G}"
# Exposure score ceiling for `systemd-analyze security` (x10: 15 = 1.5; the units score 0.8).
security_max=${LUMASLAM_SECURITY_MAX:-15}
cache=${LUMASLAM_DEPLOY_CACHE:-$HOME/.cache/lumaslam}
work=$src/build/deploy-check
rm -rf "$work"
mkdir -p "$work"

# shellcheck source=lib/steps.sh
source "$(dirname "$0")/lib/steps.sh"


# ---- 1 -----------------------------------------------------------------------------------------
step "tools (scripts/deps.sh, --deploy, --cross)"
bash scripts/deps.sh
bash scripts/deps.sh --deploy
[[ $arm64 -eq 0 ]] || bash scripts/deps.sh --cross   # qemu-aarch64, aarch64 binutils
systemd-analyze --version | head -1
lintian --version
if [[ -d /run/systemd/system ]]; then
  echo "systemd runs as PID 1 here; the checks below do not use it"
else
  echo "no systemd as PID 1 here ($(ps -p 1 -o comm=)): units verified offline; run under systemd in systemd-nspawn (step 4)"
fi

# ---- 2 -----------------------------------------------------------------------------------------
step "units: systemd-analyze verify, the two units in step"
# A root with the units at their installed path, a stand-in executable at /usr/bin/lumaslam (the
# real binary at its path is verified in the install test) and the host's targets and slices.
vroot=$work/verify-root
mkdir -p "$vroot/lib/systemd/system" "$vroot/usr/lib/systemd/system" "$vroot/usr/bin"
cp -a /lib/systemd/system/. "$vroot/usr/lib/systemd/system/"
rm -f "$vroot"/usr/lib/systemd/system/lumaslam*
for u in "${units[@]}"; do cp "systemd/$u" "$vroot/lib/systemd/system/"; done
printf '#!/bin/sh\nexit 0\n' >"$vroot/usr/bin/lumaslam"
chmod 755 "$vroot/usr/bin/lumaslam"
verify_units "$vroot" lumaslam.service lumaslam@cam0.service
ok "systemd-analyze verify: lumaslam.service, lumaslam@cam0.service (no messages)"
# The check must be able to fail: an unknown key has to be reported.
bad=$work/verify-bad
cp -a "$vroot" "$bad"
sed -i 's/^UMask=0027/UMask=0027\nNoSuchSetting=1/' "$bad/lib/systemd/system/lumaslam.service"
if (verify_units "$bad" lumaslam.service) 2>/dev/null; then
  die "systemd-analyze verify did not report an unknown key: the verify check is blind"
fi
ok "negative control: an unknown key in the unit is reported"
# The template and the plain unit must differ only in the instance lines.
norm() { sed -e '/^[[:space:]]*#/d' -e '/^[[:space:]]*$/d' -e '/^Description=/d' -e '/^Conflicts=/d' \
             -e 's/%i/default/g' "$1"; }
if ! diff -u <(norm systemd/lumaslam@.service) <(norm systemd/lumaslam.service) >"$work/units.diff"; then
  cat "$work/units.diff" >&2
  die "systemd/lumaslam.service and systemd/lumaslam@.service differ beyond the instance (diff above)"
fi
ok "lumaslam.service = lumaslam@.service with instance 'default'"

step "units: systemd-analyze security --offline (exposure score, max $security_max/10)"
for u in lumaslam@cam0.service lumaslam.service; do
  systemd-analyze security --offline=yes --root="$vroot" "$u" >"$work/security-$u.txt" 2>&1 || true
  [[ $u == *@* ]] && { grep -E '^✗' "$work/security-$u.txt" | cut -c1-120 | sed 's/  */ /2' || true; }
  grep 'Overall exposure level' "$work/security-$u.txt" || die "$u: no exposure score ($work/security-$u.txt)"
  systemd-analyze security --offline=yes --root="$vroot" --threshold="$security_max" "$u" >/dev/null 2>&1 ||
    die "$u: exposure above $security_max/10 ($work/security-$u.txt)"
done

# ---- 3 -----------------------------------------------------------------------------------------
step "amd64 package: build the lumaslam target ($build), cpack -G DEB"
if [[ ! -f "$build/CMakeCache.txt" ]]; then
  # Unity build: the package's one target compiles in about two thirds of the time.
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DLUMASLAM_BUILD_TESTS=OFF \
    -DLUMASLAM_BUILD_BENCHMARKS=OFF -DCMAKE_UNITY_BUILD=ON >/dev/null
fi
nice -n 10 cmake --build "$build" --target lumaslam --parallel "$jobs"
rm -rf "$build/packages"
(cd "$build" && cpack -G DEB >"$work/cpack-amd64.log" 2>&1) || { cat "$work/cpack-amd64.log" >&2; die "cpack failed in $build"; }
deb_amd64=$build/packages/lumaslam_${deb_version}_amd64.deb
[[ -f "$deb_amd64" ]] || die "cpack made no $deb_amd64 ($(ls "$build/packages" 2>/dev/null))"
dpkg-deb --info "$deb_amd64" | sed -n '/Package:/,$p'
[[ "$(dpkg-deb -f "$deb_amd64" Architecture)" == "$(dpkg --print-architecture)" ]] || die "$deb_amd64: wrong Architecture"
dpkg-deb --contents "$deb_amd64" | awk '{print $6}' | sed 's#^\.##; s#/$##' | sort >"$work/contents-amd64.txt"
for f in "${expected_files[@]}"; do
  grep -qx "$f" "$work/contents-amd64.txt" || die "$deb_amd64 lacks $f"
done
ok "$(wc -l <"$work/contents-amd64.txt") paths, every expected file present"
# (Lists go to files before grep -q: with pipefail, grep -q closing the pipe early makes the
# writer's SIGPIPE fail the check at random.)
dpkg-deb --ctrl-tarfile "$deb_amd64" | tar -tf - >"$work/control-files.txt"
grep -qx './conffiles' "$work/control-files.txt" || die "no conffiles"
dpkg-deb -I "$deb_amd64" conffiles | sort | tee "$work/conffiles.txt"
[[ "$(grep -c '^/etc/lumaslam/.*\.yaml$' "$work/conffiles.txt")" -eq 3 ]] || die "conffiles must list the 3 files in /etc/lumaslam"
# The maintainer scripts as shipped (POSIX sh, shellcheck clean).
mkdir -p "$work/ctrl-amd64"
dpkg-deb -e "$deb_amd64" "$work/ctrl-amd64"
for s in postinst prerm postrm; do
  [[ -x "$work/ctrl-amd64/$s" ]] || die "maintainer script $s missing or not executable"
  sh -n "$work/ctrl-amd64/$s"
  shellcheck -s sh "$work/ctrl-amd64/$s"
done
ok "postinst, prerm, postrm: sh -n and shellcheck clean"

step "amd64 package: lintian"
lintian_check() {
  local deb=$1 out rc=0
  # Shown: every tag, the overridden ones too (O:). The gate is a second run without
  # --show-overrides (with it, overridden warnings count for --fail-on).
  out=$(lintian --display-info --pedantic --show-overrides "$deb" 2>&1) || true
  printf '%s\n' "$out" | grep -E '^[EWIPO]: ' || true
  printf '%s\n' "$out" | grep -E '^[EWIPO]: ' | cut -c1 | sort | uniq -c |
    awk '{printf "%s%s %s", (NR>1?", ":"lintian: "), $1, $2} END {print " (E error, W warning, I info, P pedantic, O overridden)"}'
  lintian --fail-on error,warning "$deb" >"$work/lintian-gate.log" 2>&1 || rc=$?
  [[ $rc -eq 0 ]] || { cat "$work/lintian-gate.log" >&2; die "lintian: errors or warnings in $deb (exit $rc)"; }
}
lintian_check "$deb_amd64"

# ---- 4 -----------------------------------------------------------------------------------------
if [[ $root_test -eq 1 ]]; then
  step "install test: fresh Debian 12 root (debootstrap minbase, cached)"
  rootfs=$cache/root-bookworm-amd64
  archives=$cache/root-bookworm-amd64.archives
  mirror=${LUMASLAM_DEBIAN_MIRROR:-$(sed -n 's#^URIs:[[:space:]]*\(http[^ ]*/debian\)[[:space:]]*$#\1#p' /etc/apt/sources.list.d/debian.sources 2>/dev/null | head -1)}
  mirror=${mirror:-http://deb.debian.org/debian}
  mkdir -p "$cache" "$archives/partial"
  exec 8>"$rootfs.lock"
  flock 8
  if [[ ! -f "$rootfs/.lumaslam-root-stamp" ]]; then
    echo "creating $rootfs from $mirror (once; ~2 min, ~220 MB)"
    rm -rf "$rootfs.new"
    t0=$(date +%s)
    debootstrap --variant=minbase bookworm "$rootfs.new" "$mirror" >"$work/debootstrap.log" 2>&1 ||
      { tail -20 "$work/debootstrap.log" >&2; die "debootstrap failed (network? mirror $mirror)"; }
    rm -f "$rootfs.new"/var/cache/apt/archives/*.deb
    date -u +%FT%TZ >"$rootfs.new/.lumaslam-root-stamp"
    rm -rf "$rootfs"
    mv "$rootfs.new" "$rootfs"
    echo "debootstrap: $(( $(date +%s) - t0 )) s, $(du -sh "$rootfs" | cut -f1)"
  else
    echo "cached: $rootfs (made $(cat "$rootfs/.lumaslam-root-stamp"))"
  fi
  cp "$deb_amd64" "$work/lumaslam.deb"
  # The test runs in a private mount namespace: the overlay (the cached root stays untouched),
  # /proc and the apt archive cache vanish with it, whatever happens.
  unshare --mount --propagation private -- bash scripts/deploy_check.sh --install-test-in-namespace \
    "$rootfs" "$archives" "$work" "$version" "$deb_version" || die "install test failed"
  flock -u 8
  rm -rf "$work/root-upper" "$work/root-work"   # the installed root (~300 MB)
fi

# ---- 5 -----------------------------------------------------------------------------------------
step "maintainer scripts: against a running systemd (fake) and with DPKG_ROOT"
ms=$work/maint
mkdir -p "$ms/bin"
for tool in systemctl systemd-sysusers udevadm; do
  printf '#!/bin/sh\necho "%s $*" >>"%s/calls.log"\n' "$tool" "$ms" >"$ms/bin/$tool"
  chmod 755 "$ms/bin/$tool"
done
ctrl=$work/ctrl-amd64
# run_script EXPECTED NAME ARGS...: the calls the script makes must be exactly EXPECTED.
run_script() {
  local expected=$1; shift
  : >"$ms/calls.log"
  PATH="$ms/bin:$PATH" sh "$ctrl/$1" "${@:2}" || die "$* exited non-zero"
  if [[ "$(cat "$ms/calls.log")" != "$expected" ]]; then
    echo "expected:"; printf '%s\n' "$expected"; echo "got:"; cat "$ms/calls.log"
    die "maintainer script $* made other calls than expected"
  fi
  ok "$(printf '%-40s' "${DPKG_ROOT:+DPKG_ROOT=… }$*") -> $(paste -sd';' "$ms/calls.log" | sed "s#${DPKG_ROOT:-@@}#\$DPKG_ROOT#g")"
}
export -f run_script die ok
export ms ctrl
# A booted systemd: /run/systemd/system and /run/udev exist (tmpfs over /run, this namespace only).
unshare --mount --propagation private -- bash -euo pipefail -c '
  mount -t tmpfs tmpfs /run
  mkdir -p /run/systemd/system /run/udev
  run_script "systemd-sysusers lumaslam.conf
systemctl --system daemon-reload
udevadm trigger --subsystem-match=gpio --action=change" postinst configure ""
  run_script "systemd-sysusers lumaslam.conf
systemctl --system daemon-reload
systemctl try-restart lumaslam.service lumaslam@*.service
udevadm trigger --subsystem-match=gpio --action=change" postinst configure 0.0.9-1
  run_script "" prerm upgrade 0.1.0-1
  run_script "" postrm upgrade 0.1.0-1
  run_script "systemctl stop lumaslam.service lumaslam@*.service
systemctl --no-reload disable lumaslam.service" prerm remove
  run_script "systemctl --system daemon-reload" postrm remove
' || die "maintainer scripts (running systemd)"
# DPKG_ROOT (dpkg --root --force-script-chrootless): act on the root only, never on the host.
droot=$work/dpkg-root
mkdir -p "$droot/etc/systemd/system/multi-user.target.wants" "$droot/var/lib/lumaslam/cam0"
ln -s /lib/systemd/system/lumaslam@.service "$droot/etc/systemd/system/multi-user.target.wants/lumaslam@cam0.service"
echo '{}' >"$droot/var/lib/lumaslam/cam0/stats.json"
DPKG_ROOT=$droot run_script "systemd-sysusers --root=$droot lumaslam.conf" postinst configure ""
DPKG_ROOT=$droot run_script "systemctl --root=$droot --no-reload disable lumaslam.service lumaslam@cam0.service" prerm remove
DPKG_ROOT=$droot run_script "" postrm purge
[[ ! -e "$droot/var/lib/lumaslam" ]] || die "postrm purge left \$DPKG_ROOT/var/lib/lumaslam"
ok "postrm purge removed \$DPKG_ROOT/var/lib/lumaslam"
# No systemd (chroot, image build): nothing but systemd-sysusers.
run_script "systemd-sysusers lumaslam.conf" postinst configure ""
run_script "systemctl --no-reload disable lumaslam.service" prerm remove

# ---- 6 -----------------------------------------------------------------------------------------
if [[ $arm64 -eq 1 ]]; then
  step "arm64 package: cpack in build/aarch64"
  [[ -f build/aarch64/CMakeCache.txt ]] ||
    die "no build/aarch64: run scripts/cross.sh first (or pass --no-arm64)"
  sysroot=$(bash scripts/sysroot.sh | tail -1)
  export LUMASLAM_SYSROOT_DIR="$sysroot"
  # Packages exactly the current sources: rebuilds the lumaslam target if it is out of date
  # (a no-op after scripts/cross.sh).
  nice -n 10 cmake --build build/aarch64 --target lumaslam --parallel "$jobs"
  rm -rf build/aarch64/packages
  (cd build/aarch64 && cpack -G DEB >"$work/cpack-arm64.log" 2>&1) ||
    { cat "$work/cpack-arm64.log" >&2; die "cpack failed in build/aarch64"; }
  deb_arm64=build/aarch64/packages/lumaslam_${deb_version}_arm64.deb
  [[ -f "$deb_arm64" ]] || die "cpack made no $deb_arm64"
  dpkg-deb --info "$deb_arm64" | sed -n '/Package:/,$p'
  [[ "$(dpkg-deb -f "$deb_arm64" Architecture)" == arm64 ]] || die "$deb_arm64: Architecture is not arm64"
  dpkg-deb --contents "$deb_arm64" | awk '{print $6}' | sed 's#^\.##; s#/$##' | sort >"$work/contents-arm64.txt"
  diff -u "$work/contents-amd64.txt" "$work/contents-arm64.txt" || die "the arm64 package holds other paths than the amd64 one"
  ok "same $(wc -l <"$work/contents-arm64.txt") paths as the amd64 package"
  x=$work/arm64-x
  dpkg-deb -x "$deb_arm64" "$x"
  info=$(file -b "$x/usr/bin/lumaslam")
  echo "usr/bin/lumaslam: $info"
  [[ "$info" == ELF\ 64-bit\ LSB\ *ARM\ aarch64*stripped* && "$info" != *"not stripped"* ]] ||
    die "the packaged binary is not a stripped aarch64 ELF"
  got=$(qemu-aarch64 -L "$sysroot" "$x/usr/bin/lumaslam" --version)
  [[ "$got" == "$version" ]] || die "packaged aarch64 lumaslam --version under qemu: '$got', expected $version"
  ok "packaged aarch64 binary runs under qemu-aarch64 (--version $got)"

  step "arm64 package: Depends cover the binary's libraries; lintian"
  needed() { readelf -d "$1" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' | sort; }
  names() { tr ',' '\n' | sed 's/^ *//; s/ .*//' | grep -v '^$' | sort -u; }
  # Same libraries on both architectures ...
  diff -u <(needed "$x/usr/bin/lumaslam") <(needed "$build/src/app/lumaslam") >"$work/needed.diff" ||
    { cat "$work/needed.diff" >&2; die "the aarch64 and amd64 binaries link different libraries (diff: arm64 vs amd64)"; }
  # ... so the same packages: Depends of arm64 (packaging/debian/depends.cross) = amd64's (shlibdeps).
  dpkg-deb -f "$deb_amd64" Depends | names >"$work/depends-amd64.txt"
  dpkg-deb -f "$deb_arm64" Depends | names >"$work/depends-arm64.txt"
  diff -u "$work/depends-amd64.txt" "$work/depends-arm64.txt" ||
    die "arm64 Depends differ from the amd64 Depends (dpkg-shlibdeps): update packaging/debian/depends.cross (diff: amd64 vs arm64)"
  # Every arm64 Depends package exists for arm64: in the sysroot's closure (what apt resolved
  # for arm64), or, for a virtual package, provided by one in the arm64 archive (the sysroot's
  # private apt state, scripts/sysroot.sh).
  # shellcheck disable=SC2013  # one package a line, no spaces
  for p in $(grep -v '^systemd' "$work/depends-arm64.txt" | grep -v sysusers); do
    grep -q "^${p}_" "$sysroot/.lumaslam-sysroot-packages" && continue
    apt-cache -c "$sysroot.apt/apt.conf" showpkg "$p" >"$work/showpkg.txt" 2>/dev/null || true
    sed -n '/^Reverse Provides:/,$p' "$work/showpkg.txt" | sed 1d | grep -q . ||
      die "arm64 Depends names $p: neither in the arm64 sysroot's closure nor provided in the arm64 archive"
  done
  ok "$(needed "$x/usr/bin/lumaslam" | wc -l) DT_NEEDED libraries, the same on both architectures; arm64 Depends = amd64 Depends"
  lintian_check "$deb_arm64"
fi

step "deploy checks passed"
steps_summary
