#!/usr/bin/env bash
# Installs (or, when not root, lists) the Debian 12 packages lumaslam needs. Idempotent: it asks
# dpkg what is missing and calls apt only for that, so the demo and the test command can both
# call it every time at no cost.
#
#   scripts/deps.sh                  build + test dependencies of the host build
#   scripts/deps.sh --cross          host tools of the aarch64 cross build (cross compiler, qemu,
#                                    apt/dpkg for scripts/sysroot.sh); the target's libraries
#                                    come from the arm64 sysroot, never from the host
#   scripts/deps.sh --deploy         tools of scripts/deploy_check.sh (systemd-analyze, lintian,
#                                    dpkg-shlibdeps, debootstrap for the install-test root)
#   scripts/deps.sh [--cross|--deploy] --check  only report; exit 1 if anything is missing
#   scripts/deps.sh --libraries      print the library -dev packages, one a line (no check)
set -euo pipefail

# Libraries (all from Debian 12 main) and the tools the build and the checks use.
# LIBRARIES is also the list scripts/sysroot.sh unpacks for arm64 (it reads `deps.sh --libraries`).
LIBRARIES=(
  libeigen3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-features2d-dev
  libyaml-cpp-dev libcli11-dev libspdlog-dev libfmt-dev libexpected-dev nlohmann-json3-dev
  libzip-dev libsystemd-dev libgpiod-dev libcamera-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)
PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  "${LIBRARIES[@]}"
  clang-format clang-tidy
)

# Host tools of the cross build (scripts/cross.sh, scripts/sysroot.sh). Only amd64 packages: the
# arm64 libraries are unpacked into a separate sysroot, because installing arm64 packages into
# the host (multiarch) would remove the amd64 OpenCV and upgrade the host's libc and systemd.
CROSS_PACKAGES=(
  cmake ninja-build ccache pkg-config
  g++-aarch64-linux-gnu binutils-aarch64-linux-gnu
  qemu-user file
  apt dpkg debian-archive-keyring ca-certificates
)

# Tools of the packaging and deployment checks (scripts/deploy_check.sh): systemd-analyze
# (verify, security --offline; no running systemd needed), systemd-nspawn (the units under
# a real systemd in a container of the install-test root), lintian, dpkg-shlibdeps (CPack's
# Depends), file (CPack runs it on the installed files), debootstrap (the fresh Debian 12 root
# of the install test), util-linux (unshare, setpriv, prlimit), shellcheck (maintainer
# scripts), python3 (prctl(PR_SET_MDWE) for the MemoryDenyWriteExecute check).
DEPLOY_PACKAGES=(
  systemd systemd-container lintian dpkg-dev file debootstrap util-linux shellcheck python3
  debian-archive-keyring ca-certificates
)

check_only=0 cross=0 deploy=0
for a in "$@"; do
  case "$a" in
    --check) check_only=1 ;;
    --cross) cross=1 ;;
    --deploy) deploy=1 ;;
    --libraries) printf '%s\n' "${LIBRARIES[@]}"; exit 0 ;;
    *) echo "usage: $0 [--cross|--deploy] [--check] | --libraries" >&2; exit 2 ;;
  esac
done
[[ $cross -eq 1 && $deploy -eq 1 ]] && { echo "$0: give --cross or --deploy, not both" >&2; exit 2; }
[[ $cross -eq 1 ]] && PACKAGES=("${CROSS_PACKAGES[@]}")
[[ $deploy -eq 1 ]] && PACKAGES=("${DEPLOY_PACKAGES[@]}")

missing=()
for p in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "installed" ]] || missing+=("$p")
done

if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi

if [[ $check_only -eq 1 || $(id -u) -ne 0 ]]; then
  echo "lumaslam: missing Debian packages: ${missing[*]}" >&2
  echo "lumaslam: install them as root with: apt-get install --no-install-recommends ${missing[*]}" >&2
  exit 1
fi

if ! grep -qs 'VERSION_CODENAME=bookworm' /etc/os-release; then
  echo "lumaslam: warning: this is not Debian 12 (bookworm); package names may differ" >&2
fi
echo "lumaslam: installing ${#missing[@]} Debian packages: ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq -o DPkg::Lock::Timeout=600 --no-install-recommends "${missing[@]}" >/dev/null
echo "lumaslam: dependencies installed" >&2
