# Out-of-tree kernel modules of the HIL VMs (sourced by scripts/hil.sh; uses its apt_target, log,
# cache, arch, deb_arch, kver, src). Debian's kernels lack what the GPIO and exposure tests
# need, so they are built here from Debian's own packages of the same ABI:
#
#   vivid_exp.ko  the kernel's vivid with an exposure control (tests/hil/vivid/add_exposure.py)
#   irq_sim.ko    kernel/irq/irq_sim.c as a module (gpio-sim needs it; Debian has CONFIG_IRQ_SIM
#                 off). The one change: irq_to_desc() is not exported, so the simulated interrupt
#                 is raised with generic_handle_irq() on the number instead of the descriptor.
#   gpio-sim.ko   drivers/gpio/gpio-sim.c unchanged (configfs chips with named lines)
#   vimc.ko       drivers/media/test-drivers/vimc unchanged (the media-controller camera that
#                 libcamera has a pipeline handler for)
#
# Sources: linux-source-6.1 (only these files are extracted), linux-headers-<kver> of the
# target's flavour, its -common tree, and linux-kbuild-6.1 *of the host*: kbuild's fixdep and
# modpost are host programs, so amd64's build arm64 modules with the cross compiler too.
# Cached: the sources per package version (shared by both architectures), the modules per kernel
# and version of this recipe. On failure the modules are left out and the tests that need them
# skip, with the reason logged.
#
# Result: hil_modules_dir (the directory with the .ko files, "" if none).

hil_modules_dir=""

hil_build_modules() {
  local recipe kpkgver kmajor ksrc hdr out bdir cross=()
  recipe=$(cat "${BASH_SOURCE[0]}" "$src/tests/hil/vivid/add_exposure.py" | sha256sum | cut -c1-16)
  out=$cache/kmod-$recipe-$kver
  if [[ -f $out/ok ]]; then
    hil_modules_dir=$out
    return 0
  fi
  rm -rf "$cache"/kmod-* "$cache"/modsrc-* "$cache"/vivid_exp-*.ko  # older recipes and layouts
  if [[ $arch == aarch64 ]]; then
    command -v aarch64-linux-gnu-gcc >/dev/null ||
      { log "no aarch64-linux-gnu-gcc (scripts/deps.sh --cross): no out-of-tree modules"; return 0; }
    cross=(ARCH=arm64 CROSS_COMPILE=aarch64-linux-gnu-)
  fi
  kpkgver=$(apt_target apt-cache show "linux-image-$kver" 2>/dev/null | sed -n 's/^Version: //p' | head -1)
  [[ -n $kpkgver ]] || { log "cannot resolve the version of linux-image-$kver: no out-of-tree modules"; return 0; }
  kmajor=${kver%%.0-*}   # 6.1
  ksrc=${LUMASLAM_HIL_CACHE:-$HOME/.cache/lumaslam/hil}/ksrc-$kpkgver

  (
    exec 8>"$ksrc.lock"
    flock 8
    if [[ ! -f $ksrc/ok.2 ]]; then
      log "fetching linux-source-$kmajor, its headers and kbuild $kpkgver (once per kernel version)"
      rm -rf "$ksrc" && mkdir -p "$ksrc/deb"
      (cd "$ksrc/deb" && apt-get -q download "linux-source-$kmajor=$kpkgver" \
         "linux-headers-${kver%-*}-common=$kpkgver" "linux-kbuild-$kmajor=$kpkgver" >/dev/null 2>&1) ||
        { log "cannot download linux-source/headers/kbuild $kpkgver"; exit 1; }
      for d in "$ksrc"/deb/linux-headers-*.deb "$ksrc"/deb/linux-kbuild-*.deb; do dpkg -x "$d" "$ksrc/root"; done
      mkdir -p "$ksrc/src"
      dpkg-deb --fsys-tarfile "$ksrc"/deb/linux-source-*.deb | tar -x -O "./usr/src/linux-source-$kmajor.tar.xz" |
        tar -xJ -C "$ksrc/src" --strip-components=1 "linux-source-$kmajor/drivers/media/test-drivers/vivid" \
          "linux-source-$kmajor/drivers/media/test-drivers/vimc" \
          "linux-source-$kmajor/drivers/gpio/gpio-sim.c" "linux-source-$kmajor/drivers/gpio/gpiolib.h" \
          "linux-source-$kmajor/kernel/irq/irq_sim.c" || { log "cannot unpack linux-source-$kmajor"; exit 1; }
      rm -rf "$ksrc/deb"
      touch "$ksrc/ok.2"
    fi
    hdr=$ksrc/root/usr/src/linux-headers-$kver
    if [[ ! -f $hdr/ok ]]; then
      local tmp
      tmp=$(mktemp -d)
      (cd "$tmp" && apt_target apt-get download "linux-headers-$kver=$kpkgver" >/dev/null 2>&1) ||
        { rm -rf "$tmp"; log "cannot download linux-headers-$kver"; exit 1; }
      dpkg -x "$tmp"/linux-headers-*.deb "$ksrc/root" && rm -rf "$tmp"
      # The flavour's Makefile includes the common tree by its installed path.
      sed -i "s#^include /usr/src/#include $ksrc/root/usr/src/#" "$hdr/Makefile"
      touch "$hdr/ok"
    fi
  ) || { log "no out-of-tree modules: the exposure and GPIO tests will skip"; return 0; }
  hdr=$ksrc/root/usr/src/linux-headers-$kver

  log "building vivid_exp, irq_sim, gpio-sim and vimc for $kver"
  bdir=$(mktemp -d)
  cp -r "$ksrc/src/drivers/media/test-drivers/vivid" "$bdir/vivid"
  python3 "$src/tests/hil/vivid/add_exposure.py" "$bdir/vivid"
  mkdir "$bdir/gpio"
  cp "$ksrc/src/drivers/gpio/gpio-sim.c" "$ksrc/src/drivers/gpio/gpiolib.h" \
     "$ksrc/src/kernel/irq/irq_sim.c" "$bdir/gpio/"
  grep -q 'handle_simple_irq(irq_to_desc(irqnum));' "$bdir/gpio/irq_sim.c" ||
    { rm -rf "$bdir"; log "irq_sim.c changed upstream: no GPIO modules"; return 0; }
  sed -i 's/handle_simple_irq(irq_to_desc(irqnum));/generic_handle_irq(irqnum);/' "$bdir/gpio/irq_sim.c"
  printf '\nMODULE_LICENSE("GPL");\nMODULE_DESCRIPTION("Interrupt simulator, built as a module for lumaslam HIL tests");\n' \
    >>"$bdir/gpio/irq_sim.c"
  echo 'obj-m += irq_sim.o gpio-sim.o' >"$bdir/gpio/Kbuild"
  cp -r "$ksrc/src/drivers/media/test-drivers/vimc" "$bdir/vimc"
  local d
  for d in vivid gpio vimc; do
    make -s -C "$hdr" M="$bdir/$d" "${cross[@]}" CONFIG_VIDEO_VIMC=m modules -j2 >"$bdir/$d.log" 2>&1 ||
      { tail -20 "$bdir/$d.log" >&2; rm -rf "$bdir"; log "building the $d modules failed"; return 0; }
  done
  mkdir -p "$out.tmp"
  cp "$bdir/vivid/vivid_exp.ko" "$bdir/gpio/irq_sim.ko" "$bdir/gpio/gpio-sim.ko" \
     "$bdir/vimc/vimc.ko" "$out.tmp/"
  rm -rf "$bdir" "$out" && mv "$out.tmp" "$out" && touch "$out/ok"
  hil_modules_dir=$out
}
