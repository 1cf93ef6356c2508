#!/usr/bin/env bash
# Installs (or, when not root, lists) the Debian 12 packages lumaslam needs. Idempotent: it asks
# dpkg what is missing and calls apt only for that, so the demo and the test command can both
# call it every time at no cost.
#
#   scripts/deps.sh            build + test dependencies of the host build
#   scripts/deps.sh --check    only report; exit 1 if anything is missing
set -euo pipefail

# Libraries (all from Debian 12 main) and the tools the build and the checks use.
PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libeigen3-dev
  libopencv-core-dev libopencv-imgproc-dev libopencv-imgcodecs-dev libopencv-features2d-dev
  libyaml-cpp-dev libcli11-dev libspdlog-dev libfmt-dev libexpected-dev nlohmann-json3-dev
  libzip-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang-format clang-tidy
)

check_only=0
[[ "${1:-}" == "--check" ]] && check_only=1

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
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "lumaslam: dependencies installed" >&2
