#!/usr/bin/env bash
# The main job on its built-in default: installs what is missing, builds the release binary and
# runs `lumaslam run` on the default sequence, writing into out/demo/.
# Extra arguments are passed to `lumaslam run` (e.g. --realtime, --config FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
# Relative paths and no working-directory hash: a fresh clone in another folder reuses the cache.
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
cmake --preset release >/dev/null
cmake --build --preset release --target lumaslam
# Until `lumaslam sim` exists, the default sequence is the real EuRoC V1_01 static clip from
# ../shared/data (the repository does not ship data).
data=../shared/data/euroc_v101_static
if [[ ! -d "$data/mav0" ]]; then
  echo "demo: the default sequence $data is missing (it comes with the shared data folder beside this checkout)" >&2
  exit 3
fi
exec build/release/src/app/lumaslam run --source "dataset:$data" --out out/demo "$@"
