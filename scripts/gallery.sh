#!/usr/bin/env bash
# Regenerates docs/gallery/<preset>.png: four frames (first, 1/3, 2/3, last) of each preset's
# default sequence (seed 1, 640x480), rendered by the release binary. The sequences themselves
# go to a temporary folder and are deleted.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}" CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake --preset release >/dev/null
cmake --build --preset release --target lumaslam
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p docs/gallery
for p in $(build/release/src/app/lumaslam sim --help | sed -n 's/.*scenario: \(.*\)/\1/p' | tr -d ','); do
  build/release/src/app/lumaslam sim --preset "$p" --seed 1 --out "$tmp/$p" -q \
    --contact-sheet "docs/gallery/$p.png"
  rm -rf "${tmp:?}/$p"
done
echo "wrote docs/gallery/*.png"
