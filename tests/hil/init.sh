#!/bin/busybox sh
# PID 1 of the HIL VM (scripts/hil.sh packs it into the initramfs as /init). Mounts the 9p
# shares, builds a root with the target's /usr and /etc under the project's paths, runs
# tests/hil/guest.sh, and powers off. The guest's result goes to BUILD/hil-ARCH/rc.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
while read -r m; do insmod "/mods/$m" || echo "init: insmod $m failed"; done </mods/order
opts=trans=virtio,version=9p2000.L,msize=512000
mkdir -p /build /src /kernel
mount -t 9p -o "$opts",ro root /host &&
  mount -t 9p -o "$opts",ro src /src &&
  mount -t 9p -o "$opts" build /build &&
  mount -t 9p -o "$opts",ro kernel /kernel || { echo "init: 9p mounts failed"; poweroff -f; }
params=/build/$(sed -n 's/.*lumaslam\.params=[^ ]*\/\(hil-[^ /]*\/params\).*/\1/p' /proc/cmdline)
set -a; . "$params"; set +a
mkdir -p /lib/modules && mount --bind /kernel/lib/modules /lib/modules

# The root the binaries run in: the target's directories bound in, symlinks (usrmerge) copied,
# the project's source and build trees at their own paths.
R=/newroot
mount -t tmpfs tmpfs $R
for e in /host/*; do
  n=${e#/host/}
  if [ -L "$e" ]; then
    ln -s "$(readlink "$e")" "$R/$n"
  elif [ -d "$e" ]; then
    case $n in
      usr|etc|opt|var|lib|lib32|lib64|libx32|bin|sbin) mkdir -p "$R/$n" && mount --bind "$e" "$R/$n" ;;
    esac
  fi
done
mkdir -p $R/proc $R/sys $R/dev $R/tmp $R/run "$R$SRC" "$R$BUILD" $R/.hil
cp /bin/busybox $R/.hil/busybox  # env, sh inside the root (a sysroot has no coreutils)
mount -t proc proc $R/proc
mount -t sysfs sys $R/sys
mount --bind /dev $R/dev
mount -t tmpfs tmpfs $R/tmp
mount -t tmpfs tmpfs $R/run
mount --bind /src "$R$SRC"
mount --bind /build "$R$BUILD"
export R

if [ "$SHELL_MODE" = 1 ]; then
  echo "init: shell (the root is $R; exit to power off)"
  setsid cttyhack sh
else
  sh "/src/tests/hil/guest.sh" >"$R$OUT/guest.log" 2>&1
  echo $? >"$R$OUT/rc"
fi
sync
umount "$R$BUILD" 2>/dev/null
umount /build 2>/dev/null
poweroff -f
