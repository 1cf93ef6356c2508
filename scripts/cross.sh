#!/usr/bin/env bash
# The aarch64 cross build, end to end, as CI runs it:
#   1. host tools of the cross build (scripts/deps.sh --cross: cross g++, qemu-user, file)
#   2. the arm64 sysroot (scripts/sysroot.sh; cached outside the tree, a no-op when up to date)
#   3. cmake --preset aarch64 + build (ccache as in scripts/test.sh)
#   4. `file` must report lumaslam as an aarch64 ELF; under qemu the aarch64 lumaslam renders a
#      short simulated sequence and `run` plays it into valid outputs (end to end on the target)
#   5. ctest --preset aarch64: the unit tests under qemu-aarch64
#   6. scripts/hil.sh aarch64: the drivers' HIL tests and `lumaslam run` on an emulated arm64
#      board (qemu-system-aarch64 -M virt, Debian's arm64 kernel, vivid); skipped with the reason
#      where qemu-system-arm or the kernel package cannot be had
# Options: --no-tests (steps 1-4), --jobs N (build jobs; default: the preset's).
# Prints the wall time of every step.
set -euo pipefail
cd "$(dirname "$0")/.."

tests=1 jobs=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-tests) tests=0 ;;
    --jobs) jobs=(--parallel "${2:?--jobs needs a number}"); shift ;;
    *) echo "usage: $0 [--no-tests] [--jobs N]" >&2; exit 2 ;;
  esac
  shift
done

export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
export CCACHE_MAXSIZE="${CCACHE_MAXSIZE:-5G}"

# shellcheck source=lib/steps.sh
source "$(dirname "$0")/lib/steps.sh"

step "cross host tools (scripts/deps.sh --cross)"
bash scripts/deps.sh --cross

step "arm64 sysroot (scripts/sysroot.sh)"
sysroot=$(bash scripts/sysroot.sh | tail -1)
export LUMASLAM_SYSROOT_DIR="$sysroot"

step "configure (cmake --preset aarch64)"
cmake --preset aarch64 >/dev/null

step "build (cmake --build --preset aarch64)"
cmake --build --preset aarch64 "${jobs[@]}"

step "check: lumaslam is an aarch64 ELF and runs under qemu"
bin=build/aarch64/src/app/lumaslam
info=$(file -b "$bin")
echo "$bin: $info"
[[ "$info" == ELF\ 64-bit\ LSB\ *ARM\ aarch64* ]] || { echo "lumaslam: $bin is not an aarch64 ELF" >&2; exit 1; }
qemu-aarch64 -L "$sysroot" "$bin" --help >/dev/null ||
  { echo "lumaslam: $bin --help failed under qemu-aarch64 -L $sysroot" >&2; exit 1; }
smoke=build/aarch64/smoke
rm -rf "$smoke"
qemu-aarch64 -L "$sysroot" "$bin" sim --preset autoexp --frames 30 --width 320 --height 240 \
  --out "$smoke/seq" -q
qemu-aarch64 -L "$sysroot" "$bin" run --source "dataset:$smoke/seq" --out "$smoke/run" -q
grep -q '"in": 30' "$smoke/run/stats.json" ||
  { echo "lumaslam: aarch64 run on the simulated sequence: $smoke/run/stats.json lacks 30 frames in" >&2; exit 1; }
echo "aarch64 end to end: sim 30 frames + run -> $smoke/run/stats.json"

if [[ $tests -eq 1 ]]; then
  step "unit tests under qemu-aarch64 (ctest --preset aarch64)"
  ctest --preset aarch64
  step "hardware-in-the-loop on an emulated arm64 board (scripts/hil.sh aarch64)"
  rc=0
  bash scripts/hil.sh aarch64 build/aarch64 || rc=$?
  if [[ $rc -eq 77 ]]; then
    echo "SKIPPED: aarch64 HIL (reason above)"
  elif [[ $rc -ne 0 ]]; then
    echo "lumaslam: aarch64 HIL failed (build/aarch64/hil-aarch64/guest.log)" >&2
    exit 1
  fi
fi
step "cross build passed"
steps_summary
