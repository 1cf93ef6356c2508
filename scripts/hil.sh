#!/usr/bin/env bash
# Hardware-in-the-loop tests: boots Debian 12's own kernel under qemu (TCG) with the kernel's
# virtual devices (vivid, and gpio-sim built out of tree) and runs tests/hil/guest.sh in it against the project's binaries
# (docs/CAMERAS.md, issue 7).
#
#   scripts/hil.sh x86_64|aarch64 BUILD_DIR [--shell]
#
# BUILD_DIR: a build of that architecture (build/dev, build/aarch64). The guest sees the
# target's root file system read-only (x86_64: this machine's /; aarch64: the arm64 sysroot of
# scripts/sysroot.sh), the source tree read-only and BUILD_DIR read-write, all over virtio-9p at
# the same paths as here, so the binaries run unchanged. Results: BUILD_DIR/hil-ARCH/ (guest
# log, test XML, `lumaslam run` outputs) and the exit code of the guest's tests.
#
# Cache (outside the tree, kept between runs): ${LUMASLAM_HIL_CACHE:-~/.cache/lumaslam/hil}/ARCH:
# the kernel package unpacked (vmlinuz + modules, depmod'ed) and the initramfs (busybox, the
# 9p/virtio modules, the init script), rebuilt only when the kernel ABI or this script changes.
#
# Exit: the guest tests' status; 77 (skipped) with the reason when qemu, busybox or the kernel
# cannot be had (not root and missing packages, or no network for the kernel package).
set -euo pipefail

die() { echo "hil: $*" >&2; exit 1; }
skip() { echo "hil: SKIPPED: $*" >&2; exit 77; }
log() { echo "hil: $*" >&2; }

[[ $# -ge 2 ]] || { echo "usage: $0 x86_64|aarch64 BUILD_DIR [--shell]" >&2; exit 2; }
arch=$1
build=$(realpath "$2")
shell_mode=0
[[ ${3:-} == --shell ]] && shell_mode=1
src=$(cd "$(dirname "$0")/.." && pwd)
[[ -x "$build/src/app/lumaslam" ]] || die "$build/src/app/lumaslam not built"

case "$arch" in
  x86_64) deb_arch=amd64; qemu=qemu-system-x86_64; qemu_pkg=qemu-system-x86; console=ttyS0
          busybox_pkg=busybox-static; rootfs=/ ;;
  aarch64) deb_arch=arm64; qemu=qemu-system-aarch64; qemu_pkg=qemu-system-arm; console=ttyAMA0
           busybox_pkg=busybox-static; rootfs=${LUMASLAM_SYSROOT:-$HOME/.cache/lumaslam/sysroot-arm64-bookworm} ;;
  *) die "unknown architecture '$arch' (x86_64 or aarch64)" ;;
esac

# ---- host tools -----------------------------------------------------------------------------
need=()
command -v "$qemu" >/dev/null || need+=("$qemu_pkg")
command -v cpio >/dev/null || need+=(cpio)
command -v depmod >/dev/null || need+=(kmod)
[[ -x /bin/busybox || $arch != x86_64 ]] || need+=(busybox-static)
if [[ $arch == x86_64 ]]; then  # the guest's root is this machine's: libcamera's test needs these
  [[ -x /lib/systemd/systemd-udevd ]] || need+=(udev)
  compgen -G "/usr/lib/*/libcamera/ipa_vimc.so" >/dev/null || need+=(libcamera-ipa)
fi
if [[ ${#need[@]} -gt 0 ]]; then
  if [[ $(id -u) -eq 0 ]]; then
    log "installing ${need[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" \
      >/dev/null 2>&1 || skip "cannot install ${need[*]} (apt-get failed)"
  else
    skip "missing Debian packages ${need[*]} (as root: apt-get install ${need[*]})"
  fi
fi
[[ -d "$rootfs/usr" ]] || skip "no $arch root file system at $rootfs (run scripts/sysroot.sh)"

cache=${LUMASLAM_HIL_CACHE:-$HOME/.cache/lumaslam/hil}/$arch
mkdir -p "$cache"
exec 9>"$cache.lock"
flock 9

# apt for the target architecture: the host's for amd64, the sysroot's private config for arm64.
apt_target() {  # apt_target apt-get|apt-cache ARGS...
  local tool=$1
  shift
  if [[ $deb_arch == amd64 ]]; then
    "$tool" -q "$@"
  else
    local conf=${rootfs}.apt/apt.conf
    [[ -f $conf ]] || skip "no arm64 apt configuration at $conf (run scripts/sysroot.sh)"
    "$tool" -c "$conf" -q -o Debug::NoLocking=true "$@"
  fi
}

# ---- kernel ----------------------------------------------------------------------------------
kver_file=$cache/kernel-version
if [[ ! -f $kver_file || -n $(find "$kver_file" -mtime +7 2>/dev/null) ]]; then
  dep=$(apt_target apt-cache depends "linux-image-$deb_arch" 2>/dev/null | sed -n 's/^ *Depends: \(linux-image-[0-9].*\)$/\1/p' | head -1)
  [[ -n $dep ]] || { [[ -f $kver_file ]] || skip "cannot resolve linux-image-$deb_arch (apt lists?)"; }
  [[ -n $dep ]] && echo "${dep#linux-image-}" >"$kver_file"
fi
kver=$(cat "$kver_file")
kdir=$cache/kernel-$kver
if [[ ! -f $kdir/ok ]]; then
  log "fetching linux-image-$kver"
  rm -rf "$kdir" && mkdir -p "$kdir/deb"
  (cd "$kdir/deb" && apt_target apt-get download "linux-image-$kver" >/dev/null 2>&1) ||
    skip "cannot download linux-image-$kver"
  dpkg -x "$kdir"/deb/*.deb "$kdir/root"
  rm -rf "$kdir/deb"
  depmod -b "$kdir/root" "$kver"
  touch "$kdir/ok"
fi
modroot=$kdir/root/lib/modules/$kver
vmlinuz=$kdir/root/boot/vmlinuz-$kver

# busybox of the target architecture
if [[ $arch == x86_64 ]]; then
  busybox=/bin/busybox
else
  busybox=$cache/busybox
  if [[ ! -x $busybox ]]; then
    log "fetching busybox-static:arm64"
    tmp=$(mktemp -d)
    (cd "$tmp" && apt_target apt-get download busybox-static >/dev/null 2>&1) || skip "cannot download busybox-static (arm64)"
    dpkg -x "$tmp"/busybox-static_*.deb "$tmp/x" && cp "$tmp/x/bin/busybox" "$busybox"
    rm -rf "$tmp"
  fi
fi

# ---- out-of-tree modules -------------------------------------------------------------------
# vivid_exp, irq_sim, gpio-sim from Debian's kernel source and headers (scripts/lib/hil_modules.sh).
# shellcheck source=lib/hil_modules.sh
source "$src/scripts/lib/hil_modules.sh"
hil_build_modules
mkdir -p "$kdir/root/lumaslam-extra"
rm -f "$kdir/root/lumaslam-extra/"*.ko
[[ -n $hil_modules_dir ]] && cp "$hil_modules_dir"/*.ko "$kdir/root/lumaslam-extra/"

# ---- initramfs -------------------------------------------------------------------------------
# The modules needed to reach the 9p shares, in load order (modprobe resolves the closure).
boot_modules=(virtio_pci 9pnet_virtio 9p)
stamp=$(cat "$0" "$src/tests/hil/init.sh" | sha256sum | cut -c1-16)-$kver
initrd=$cache/initrd-$stamp.cpio.gz
if [[ ! -f $initrd ]]; then
  log "building the initramfs"
  rm -f "$cache"/initrd-*.cpio.gz
  ird=$(mktemp -d)
  mkdir -p "$ird"/{bin,dev,proc,sys,tmp,mods,host,newroot}
  cp "$busybox" "$ird/bin/busybox"
  : >"$ird/mods/order"
  for m in "${boot_modules[@]}"; do
    modprobe -d "$kdir/root" -S "$kver" --show-depends "$m" | while read -r cmd path _; do
      [[ $cmd == insmod ]] || continue
      base=$(basename "$path")
      grep -qx "$base" "$ird/mods/order" && continue
      cp "$path" "$ird/mods/" && echo "$base" >>"$ird/mods/order"
    done
  done
  cp "$src/tests/hil/init.sh" "$ird/init" && chmod +x "$ird/init"
  (cd "$ird" && find . | cpio -o -H newc --quiet | gzip -1) >"$initrd.tmp" && mv "$initrd.tmp" "$initrd"
  rm -rf "$ird"
fi

# ---- run -------------------------------------------------------------------------------------
out=$build/hil-$arch
rm -rf "$out" && mkdir -p "$out"
cat >"$out/params" <<P
SRC=$src
BUILD=$build
OUT=$out
ARCH=$arch
KVER=$kver
MODROOT=$modroot
SHELL_MODE=$shell_mode
P
# Extra guest settings (HIL_RUN_SECONDS=..., HIL_SKIP_DRIVER_TESTS=1) from the environment.
[[ -n ${LUMASLAM_HIL_EXTRA:-} ]] && cat "$LUMASLAM_HIL_EXTRA" >>"$out/params"
case "$arch" in
  x86_64) machine=(-M q35 -cpu max) ;;
  aarch64) machine=(-M virt -cpu cortex-a72) ;;
esac
serial=(-serial "file:$out/console.log")
[[ $shell_mode -eq 1 ]] && serial=(-serial mon:stdio)
log "booting $arch kernel $kver (TCG); console: $out/console.log"
t0=$(date +%s)
set +e
timeout "${LUMASLAM_HIL_TIMEOUT:-900}" "$qemu" "${machine[@]}" -accel tcg -smp 2 -m 1536 \
  -nographic -monitor none -nic none "${serial[@]}" -no-reboot \
  -kernel "$vmlinuz" -initrd "$initrd" \
  -append "console=$console panic=-1 quiet loglevel=4 lumaslam.params=$out/params" \
  -virtfs "local,path=$rootfs,mount_tag=root,security_model=none,readonly=on,multidevs=remap" \
  -virtfs "local,path=$src,mount_tag=src,security_model=none,readonly=on" \
  -virtfs "local,path=$build,mount_tag=build,security_model=none" \
  -virtfs "local,path=$kdir/root,mount_tag=kernel,security_model=none,readonly=on"
qrc=$?
set -e
t1=$(date +%s)
log "VM ran $((t1 - t0)) s (boot + tests + power-off), qemu exit $qrc"
[[ $qrc -eq 124 ]] && { tail -40 "$out/console.log" >&2; die "VM timed out"; }
[[ -f $out/rc ]] || { tail -40 "$out/console.log" >&2; die "the guest wrote no result (see $out/console.log)"; }
rc=$(cat "$out/rc")
[[ -f $out/guest.log ]] && cat "$out/guest.log"
echo "$((t1 - t0))" >"$out/vm_seconds"
exit "$rc"
