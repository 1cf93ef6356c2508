#!/usr/bin/env bash
# The main job on its built-in default, no camera needed: installs what is missing, builds the
# release binary, renders the default simulated sequence (`lumaslam sim --preset autoexp`, seed 1,
# 20 s at 640x480 with auto-exposure, exact truth beside it), runs `lumaslam run` on it (the SLAM
# on frames corrected with the sequence's calibration: `--photometric auto` picks its pcalib.txt
# and vignette.png) and prints the trajectory's accuracy against the truth (`lumaslam eval`,
# Sim(3) alignment). Everything goes into out/demo/ (the sequence in out/demo/sequence/).
# Extra arguments are passed to `lumaslam run` (e.g. --realtime, --config FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
# Relative paths and no working-directory hash: a fresh clone in another folder reuses the cache.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake --preset release >/dev/null
cmake --build --preset release --target lumaslam
bin=build/release/src/app/lumaslam
seq=out/demo/sequence
mkdir -p out/demo
"$bin" sim --preset autoexp --seed 1 --out "$seq" --force --contact-sheet out/demo/sequence.png
"$bin" run --source "dataset:$seq" --out out/demo "$@"
"$bin" eval --gt "$seq" --est out/demo/trajectory.txt --align sim3 --plot out/demo/trajectory.svg
