#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run calls exactly this):
#   1. installs missing Debian packages (scripts/deps.sh)
#   2. format check (clang-format) over every tracked C++ file
#   3. dev build (warnings as errors) + every ctest test (unit, integration, and hil: the V4L2,
#      libcamera and GPIO drivers and `lumaslam run` against the kernel's vivid, vimc and
#      gpio-sim in an x86_64 VM, scripts/hil.sh; skipped with the reason where qemu or the
#      kernel packages cannot be had)
#   4. clang-tidy over src/, tests/ and bench/
#   5. ASan+UBSan build + every unit and integration test
#   6. TSan build of the threaded tests (label tsan) + those tests
#   7. aarch64 cross build (scripts/cross.sh): arm64 sysroot cached in ~/.cache/lumaslam, `file`
#      check, the aarch64 binary's sim + run end to end under qemu-aarch64, and every unit test
#      under qemu-aarch64 (ctest --preset aarch64), and the HIL tests on an emulated arm64 board
#   8. deployment (scripts/deploy_check.sh, root only): systemd-analyze verify/security of the
#      units, .deb for amd64 (and arm64 after step 7), lintian, install into a fresh Debian root,
#      the units run under systemd in systemd-nspawn (READY, watchdog, SIGTERM drain, restarts)
# Options: --quick (steps 1-3 only), --no-sanitizers (skip 5-6), --no-tidy (skip 4),
# --no-cross (skip 7 and the arm64 package), --no-deploy (skip 8).
# Build trees live in build/<preset>; ccache (when installed) makes re-runs cheap.
set -euo pipefail
cd "$(dirname "$0")/.."

quick=0 sanitizers=1 tidy=1 cross=1 deploy=1
for a in "$@"; do
  case "$a" in
    --quick) quick=1 ;;
    --no-sanitizers) sanitizers=0 ;;
    --no-tidy) tidy=0 ;;
    --no-cross) cross=0 ;;
    --no-deploy) deploy=0 ;;
    *) echo "usage: $0 [--quick] [--no-sanitizers] [--no-tidy] [--no-cross] [--no-deploy]" >&2; exit 2 ;;
  esac
done
[[ $quick -eq 1 ]] && { sanitizers=0; tidy=0; cross=0; deploy=0; }

bash scripts/deps.sh
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
# Relative paths and no working-directory hash: a fresh clone in another folder reuses the cache.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
export CCACHE_MAXSIZE="${CCACHE_MAXSIZE:-5G}"
# shellcheck source=lib/steps.sh
source scripts/lib/steps.sh

step "format check (clang-format)"
bash scripts/lint.sh format

step "dev build"
cmake --preset dev >/dev/null
cmake --build --preset dev
step "dev tests"
ctest --preset dev

if [[ $tidy -eq 1 ]]; then
  step "clang-tidy"
  bash scripts/lint.sh tidy build/dev
fi

if [[ $sanitizers -eq 1 ]]; then
  step "asan+ubsan build"
  cmake --preset asan >/dev/null
  cmake --build --preset asan
  step "asan+ubsan tests"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
    ctest --preset asan -LE 'benchmark|hil'
  step "tsan build (threaded tests)"
  cmake --preset tsan >/dev/null
  mapfile -t tsan_targets < <(cmake --build build/tsan --target help | sed -n 's/^\(pipeline_[a-z0-9_]*_test\):.*/\1/p')
  cmake --build --preset tsan --target "${tsan_targets[@]}"
  step "tsan tests"
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 ctest --preset tsan
fi
if [[ $cross -eq 1 ]]; then
  step "aarch64 cross build + unit tests under qemu (scripts/cross.sh)"
  bash scripts/cross.sh
fi
if [[ $deploy -eq 1 ]]; then
  if [[ $(id -u) -eq 0 ]]; then
    step "deployment: units, packages, install test (scripts/deploy_check.sh)"
    bash scripts/deploy_check.sh $([[ $cross -eq 1 ]] || echo --no-arm64)
  else
    echo "SKIPPED: deployment checks (scripts/deploy_check.sh) need root (chroot, mounts, nspawn)"
  fi
fi
echo "all test stages passed"
steps_summary
