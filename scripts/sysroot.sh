#!/usr/bin/env bash
# Builds and caches the arm64 (Debian 12) sysroot the aarch64 cross build compiles, links and runs
# its tests against (toolchains/aarch64-linux-gnu.cmake). Outside the source tree:
#   ${LUMASLAM_SYSROOT_DIR:-$HOME/.cache/lumaslam/sysroot-arm64-bookworm}
#
# How: a private apt configuration (its own state, cache and sources list copied from the host's
# bookworm sources, APT::Architecture "arm64") resolves the dependency closure of the packages
# below and downloads them; each .deb is unpacked with `dpkg -x`. Nothing is installed into the
# host: arm64 packages there (multiarch) would remove the amd64 OpenCV and upgrade libc/systemd.
# Then the fix-ups that maintainer scripts / update-alternatives would have made on a real board.
#
# Idempotent: a stamp file holds the hash of the package list (and of the fix-up format); when it
# matches, the script does nothing. The new tree is built beside the old one and swapped in at the
# end, so an interrupted run leaves the previous sysroot (or none), never half of one.
#
#   scripts/sysroot.sh            build if missing or out of date, print the path
#   scripts/sysroot.sh --force    rebuild even if the stamp matches
#   scripts/sysroot.sh --print    only print the path (no check, no build)
# Needs network (the Debian mirror), no root. Host tools: scripts/deps.sh --cross.
set -euo pipefail
cd "$(dirname "$0")/.."

SYSROOT="${LUMASLAM_SYSROOT_DIR:-$HOME/.cache/lumaslam/sysroot-arm64-bookworm}"
ARCH=arm64
SUITE=bookworm
# Bump when the fix-ups below change, so cached sysroots are rebuilt.
FORMAT=1

# The host build's libraries (scripts/deps.sh) plus what later issues need (Ceres for the
# optimiser, libcamera/gpiod for the camera and trigger drivers, libsystemd for sd_notify) so
# that the sysroot need not be rebuilt for them, plus the C/C++ runtime the cross compiler
# links against.
mapfile -t PACKAGES < <(bash scripts/deps.sh --libraries)
PACKAGES+=(
  libc6-dev libstdc++-12-dev libgcc-12-dev
  libceres-dev libcamera-dev libgpiod-dev libsystemd-dev
  libcamera-ipa udev  # the HIL VM's libcamera test: vimc's IPA module, systemd-udevd
)

die() { echo "lumaslam: sysroot: $*" >&2; exit 1; }

force=0
for a in "$@"; do
  case "$a" in
    --force) force=1 ;;
    --print) echo "$SYSROOT"; exit 0 ;;
    *) echo "usage: $0 [--force|--print]" >&2; exit 2 ;;
  esac
done

stamp_value=$( { echo "format=$FORMAT arch=$ARCH suite=$SUITE"; printf '%s\n' "${PACKAGES[@]}" | sort -u; } |
               sha256sum | cut -d' ' -f1)
stamp="$SYSROOT/.lumaslam-sysroot-stamp"
if [[ $force -eq 0 && -f "$stamp" && "$(cat "$stamp")" == "$stamp_value" ]]; then
  echo "$SYSROOT"
  exit 0
fi

# ---- host tools ---------------------------------------------------------------------------------
# Installs what is missing when root; otherwise lists it with the apt-get line and exits 1.
bash scripts/deps.sh --cross
for tool in apt-get dpkg-deb sha256sum realpath find sed flock; do
  command -v "$tool" >/dev/null ||
    die "'$tool' not found; install the cross build's host tools with: scripts/deps.sh --cross"
done

start=$(date +%s)
log() { echo "lumaslam: sysroot [$(( $(date +%s) - start ))s]: $*" >&2; }

parent=$(dirname "$SYSROOT")
mkdir -p "$parent"
# One build at a time (two CI jobs, or cross.sh beside a manual run); the second one waits and
# then finds the stamp written.
exec 9>"$SYSROOT.lock"
if ! flock -n 9; then
  log "another scripts/sysroot.sh is building $SYSROOT; waiting for it"
  flock 9
fi
if [[ $force -eq 0 && -f "$stamp" && "$(cat "$stamp")" == "$stamp_value" ]]; then
  echo "$SYSROOT"
  exit 0
fi
rm -rf "$SYSROOT".new.* "$SYSROOT".old.*   # left by a run that was killed
work="$SYSROOT.apt"      # private apt state + cache (kept: `apt-get update` is then incremental)
new="$SYSROOT.new.$$"
trap 'rm -rf "$new"' EXIT

# ---- private apt configuration ------------------------------------------------------------------
mkdir -p "$work"/{state/lists/partial,cache/archives/partial,etc/sources.list.d,etc/preferences.d}
: >"$work/state/status"
: >"$work/etc/preferences"

# Sources: the host's bookworm 'deb' entries (one-line and deb822 formats), arch restrictions
# dropped; LUMASLAM_SYSROOT_SOURCES=file overrides with a sources.list of your own.
sources="$work/etc/sources.list"
: >"$sources"
: >"$work/etc/sources.list.d/host.sources"
if [[ -n "${LUMASLAM_SYSROOT_SOURCES:-}" ]]; then
  [[ -f "$LUMASLAM_SYSROOT_SOURCES" ]] || die "LUMASLAM_SYSROOT_SOURCES=$LUMASLAM_SYSROOT_SOURCES: no such file"
  cp "$LUMASLAM_SYSROOT_SOURCES" "$sources"
else
  shopt -s nullglob
  for f in /etc/apt/sources.list /etc/apt/sources.list.d/*.list; do
    [[ -f "$f" ]] || continue
    sed -nE '/^[[:space:]]*deb[[:space:]].*[[:space:]]'"$SUITE"'([-[:space:]]|$)/{s/arch=[^] ]*//;s/\[[[:space:]]*\][[:space:]]*//;p}' "$f" >>"$sources"
  done
  for f in /etc/apt/sources.list.d/*.sources; do
    # Keep the stanzas with 'deb' for $SUITE*, as 'Types: deb' (no deb-src), without Architectures.
    awk -v suite="$SUITE" 'BEGIN { RS=""; ORS="\n\n" }
      $0 ~ "(^|\n)Types:[^\n]*(^|[ \t])deb([ \t]|\n|$)" && $0 ~ "(^|\n)Suites:[^\n]*" suite &&
      $0 !~ "(^|\n)Enabled:[ \t]*no" {
        n = split($0, l, "\n")
        for (i = 1; i <= n; i++) {
          if (l[i] ~ /^Architectures:/) continue
          if (l[i] ~ /^Types:/) l[i] = "Types: deb"
          printf "%s\n", l[i]
        }
        printf "\n" }' "$f" >>"$work/etc/sources.list.d/host.sources"
  done
  shopt -u nullglob
  if [[ ! -s "$sources" && ! -s "$work/etc/sources.list.d/host.sources" ]]; then
    log "no bookworm entries in the host's apt sources; using deb.debian.org"
    echo "deb http://deb.debian.org/debian $SUITE main" >"$sources"
    echo "deb http://deb.debian.org/debian-security $SUITE-security main" >>"$sources"
  fi
fi

# Read after the host's apt.conf.d (whose proxy settings still apply), so these win.
conf="$work/apt.conf"
cat >"$conf" <<EOF
APT::Architecture "$ARCH";
APT::Architectures { "$ARCH"; };
APT::Install-Recommends "false";
APT::Install-Suggests "false";
APT::Sandbox::User "root";
Dir::State "$work/state";
Dir::State::status "$work/state/status";
Dir::Cache "$work/cache";
Dir::Etc::SourceList "$sources";
Dir::Etc::SourceParts "$work/etc/sources.list.d";
Dir::Etc::Preferences "$work/etc/preferences";
Dir::Etc::PreferencesParts "$work/etc/preferences.d";
EOF
apt_() { apt-get -c "$conf" -q -o Debug::NoLocking=true "$@"; }

# ---- resolve + download -------------------------------------------------------------------------
log "apt-get update (arm64, private state in $work)"
apt_ update >"$work/update.log" 2>&1 || { tail -20 "$work/update.log" >&2; die "apt-get update failed (network? sources: $sources)"; }
log "resolving and downloading the closure of ${#PACKAGES[@]} packages"
apt_ -y install --download-only "${PACKAGES[@]}" >"$work/install.log" 2>&1 ||
  { tail -20 "$work/install.log" >&2; die "apt-get install --download-only failed (log: $work/install.log)"; }

# Exactly the .debs of this closure (the cache may hold other versions from earlier runs), from
# apt's own plan against the empty status file.
mapfile -t closure < <(apt_ -s install "${PACKAGES[@]}" 2>/dev/null | sed -n 's/^Inst \([^ ]*\) (\([^ ]*\) .*/\1_\2/p')
[[ ${#closure[@]} -gt 0 ]] || die "apt resolved no packages (log: $work/install.log)"
debs=()
for pv in "${closure[@]}"; do
  name=${pv%%_*} ver=${pv#*_}
  ver_file=${ver//:/%3a}
  matches=("$work"/cache/archives/"${name}_${ver_file}"_*.deb)
  [[ -f "${matches[0]}" ]] || die "downloaded .deb for $name $ver not found in $work/cache/archives"
  debs+=("${matches[0]}")
done
log "unpacking ${#debs[@]} packages into $new"

# ---- unpack -------------------------------------------------------------------------------------
rm -rf "$new"
mkdir -p "$new"
for d in "${debs[@]}"; do
  dpkg-deb -x "$d" "$new" || die "dpkg -x failed on $d"
done
printf '%s\n' "${closure[@]}" | sort >"$new/.lumaslam-sysroot-packages"

# ---- fix-ups ------------------------------------------------------------------------------------
triplet=aarch64-linux-gnu
# 1. Absolute symlinks (libfoo.so -> /lib/aarch64-linux-gnu/libfoo.so.1, the dynamic loader) would
#    point into the host; make them relative inside the sysroot.
n_links=0
while IFS= read -r -d '' link; do
  target=$(readlink "$link")
  [[ "$target" == /* ]] || continue
  ln -sfn "$(realpath -ms --relative-to="$(dirname "$link")" "$new$target")" "$link"
  n_links=$((n_links + 1))
done < <(find "$new" -type l -print0)
log "rewrote $n_links absolute symlinks as relative"

# 2. The libblas/liblapack links update-alternatives makes on a real system: Ceres' targets link
#    <libdir>/libblas.so and liblapack.so, and the dynamic loader (no ld.so.conf.d in effect under
#    qemu) needs libblas.so.3/liblapack.so.3 in <libdir>. Same choice as the alternatives'
#    priorities: OpenBLAS (100) > ATLAS (35) > the reference implementation (10).
libdir="$new/usr/lib/$triplet"
for lib in libblas.so.3 libblas.so liblapack.so.3 liblapack.so; do
  [[ -e "$libdir/$lib" ]] && continue
  kind=${lib#lib}; kind=${kind%%.*}   # blas | lapack
  for dir in openblas-pthread atlas "$kind"; do
    if [[ -e "$libdir/$dir/$lib" ]]; then ln -sfn "$dir/$lib" "$libdir/$lib"; break; fi
  done
done
for lib in libblas.so.3 liblapack.so.3; do
  [[ -e "$libdir/$lib" ]] || die "$lib missing after unpacking (no BLAS/LAPACK package in the closure?)"
done

# 3. Exported CMake configs that carry absolute /usr/... or /lib/... paths (Ceres' targets list
#    /usr/lib/<triplet>/libglog.so etc.): re-root them at ${CMAKE_SYSROOT}, which the toolchain
#    file sets, so the sysroot stays valid if it is moved.
n_cfg=0
while IFS= read -r -d '' f; do
  if grep -qE '(^|[";[:space:]])/(usr/)?(lib|include)/' "$f"; then
    sed -i -E 's#(^|[";[:space:]])(/(usr/)?(lib|include)/)#\1${CMAKE_SYSROOT}\2#g' "$f"
    n_cfg=$((n_cfg + 1))
  fi
done < <(find "$new/usr/lib" "$new/usr/share" -path '*/cmake/*' -name '*.cmake' -type f -print0 2>/dev/null)
log "re-rooted absolute paths in $n_cfg CMake config files"

# 4. pkg-config files with absolute library paths outside -L/-I (PKG_CONFIG_SYSROOT_DIR only
#    prefixes -L and -I): same re-rooting, spelled with pc_sysrootdir.
while IFS= read -r -d '' f; do
  if grep -qE '^Libs.*[[:space:]]/(usr/)?lib/' "$f"; then
    sed -i -E '/^Libs/s#([[:space:]])(/(usr/)?lib/)#\1${pc_sysrootdir}\2#g' "$f"
  fi
done < <(find "$new/usr/lib/$triplet/pkgconfig" "$new/usr/share/pkgconfig" -name '*.pc' -print0 2>/dev/null)

# ---- sanity + swap in ---------------------------------------------------------------------------
for must in lib/ld-linux-aarch64.so.1 usr/include/c++/12/vector usr/include/opencv4/opencv2/core.hpp \
            usr/lib/$triplet/libc.so usr/lib/$triplet/cmake/Ceres/CeresConfig.cmake; do
  [[ -e "$new/$must" ]] || die "sysroot incomplete: $must missing"
done
echo "$stamp_value" >"$new/.lumaslam-sysroot-stamp"
if [[ -e "$SYSROOT" ]]; then
  old="$SYSROOT.old.$$"
  mv "$SYSROOT" "$old"
  mv "$new" "$SYSROOT"
  rm -rf "$old"
else
  mv "$new" "$SYSROOT"
fi
trap - EXIT
# The .debs are not needed any more (a rebuild re-downloads what changed); keep the lists.
apt_ clean >/dev/null 2>&1 || true
log "done: ${#debs[@]} packages, $(du -sh "$SYSROOT" | cut -f1) in $SYSROOT"
echo "$SYSROOT"
