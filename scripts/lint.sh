#!/usr/bin/env bash
# lint.sh format        check clang-format (exit 1 and list files that differ)
# lint.sh fix           reformat in place
# lint.sh tidy BUILD    clang-tidy (.clang-tidy, warnings are errors) with BUILD/compile_commands.json;
#                       files whose analysed input is unchanged since a clean run are skipped
#                       (the local cache, and the clean keys committed in .ci/tidy-clean.keys,
#                       which a clean run over every file rewrites: commit it with the change)
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.h' '*.hpp' '*.cpp' | grep -v '^build/')
case "${1:-}" in
  format)
    bad=()
    for f in "${files[@]}"; do
      [[ -f "$f" ]] || continue
      clang-format --dry-run -Werror "$f" >/dev/null 2>&1 || bad+=("$f")
    done
    if [[ ${#bad[@]} -gt 0 ]]; then
      echo "clang-format: these files differ from .clang-format (run scripts/lint.sh fix):" >&2
      printf '  %s\n' "${bad[@]}" >&2
      exit 1
    fi
    echo "clang-format: ${#files[@]} files clean"
    ;;
  fix)
    clang-format -i "${files[@]}"
    ;;
  tidy)
    build="${2:?usage: lint.sh tidy BUILD_DIR}"
    mapfile -t srcs < <(printf '%s\n' "${files[@]}" | grep '\.cpp$' | grep -E '^(src|drivers|tests|bench)/')
    # Only files whose preprocessed input changed since their last clean run (scripts/lib/tidy_cache.py).
    python3 scripts/lib/tidy_cache.py --keys .ci/tidy-clean.keys "$build" "$PWD" "${srcs[@]}" >"$build/clang-tidy.log" 2>&1 || {
      grep -E 'warning:|error:|not in ' "$build/clang-tidy.log" | sort -u | head -50 >&2
      echo "clang-tidy: failed (full log: $build/clang-tidy.log)" >&2
      exit 1
    }
    grep '^clang-tidy:' "$build/clang-tidy.log"
    echo "clang-tidy: ${#srcs[@]} files clean"
    ;;
  *)
    echo "usage: $0 format|fix|tidy BUILD_DIR" >&2; exit 2 ;;
esac
