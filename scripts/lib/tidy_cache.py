#!/usr/bin/env python3
"""clang-tidy with a result cache: runs clang-tidy only on files whose analysed input changed.

Usage: tidy_cache.py [--keys KEYS_FILE] BUILD_DIR SRC_ROOT FILE...   (exit 0 clean, 1 findings, 2 usage)

Why: clang-tidy over the whole tree costs 10-15 minutes of a 40-minute CI budget on a shared
2-core machine, yet most commits touch a handful of files. A file's clang-tidy result depends
only on (clang-tidy version, the .clang-tidy files, its compile flags, and the text the compiler
sees: the file with every header it includes). The key hashes exactly those — the preprocessed
translation unit with comments kept (so NOLINT markers count) and without line markers, with
the source root replaced by a placeholder so clones in other folders share the cache. Only clean
results are cached; a file with findings is re-analysed every time until it is clean.

Cache: $LUMASLAM_TIDY_CACHE or ~/.cache/lumaslam/clang-tidy (one empty file per clean key).

--keys KEYS_FILE: a committed list of clean keys (.ci/tidy-clean.keys, one per line), read as
more cache entries and rewritten (temp + rename) with exactly the given files' keys when every
one of them is clean. A fresh clone on a fresh machine then re-analyses only what differs from
the last clean run that was committed: a file whose text, included headers (the system's too),
flags, clang-tidy version or .clang-tidy changed has a new key and is analysed again.
"""

import concurrent.futures
import hashlib
import json
import os
import shlex
import subprocess
import sys


def tidy_config_digest(src_root):
    h = hashlib.sha256()
    h.update(subprocess.run(["clang-tidy", "--version"], capture_output=True, text=True,
                            check=True).stdout.encode())
    for d, dirs, files in os.walk(src_root):
        dirs[:] = [x for x in dirs if x not in (".git", "build", "out")]
        if ".clang-tidy" in files:
            p = os.path.join(d, ".clang-tidy")
            h.update(os.path.relpath(p, src_root).encode())
            with open(p, "rb") as f:
                h.update(f.read())
    return h.hexdigest()


def preprocess_args(entry):
    args = entry["arguments"] if "arguments" in entry else shlex.split(entry["command"])
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
            continue
        if a == "-o":
            skip = True
            continue
        if a == "-c":
            continue
        out.append(a)
    return out + ["-E", "-P", "-C", "-o", "-"]


def key_of(entry, src_root, config_digest):
    args = preprocess_args(entry)
    r = subprocess.run(args, cwd=entry["directory"], capture_output=True, check=False)
    if r.returncode != 0:
        return None  # let clang-tidy report the problem
    h = hashlib.sha256()
    h.update(config_digest.encode())
    root = src_root.encode()
    h.update(" ".join(args).replace(src_root, "@SRC@").encode())
    h.update(os.path.relpath(entry["file"], src_root).encode())
    h.update(r.stdout.replace(root, b"@SRC@"))
    return h.hexdigest()


def run_tidy(build, path):
    r = subprocess.run(["clang-tidy", "--quiet", "-p", build, path], capture_output=True,
                       text=True, check=False)
    return r.returncode, r.stdout + r.stderr


def main():
    argv = sys.argv[1:]
    keys_file = None
    if len(argv) >= 2 and argv[0] == "--keys":
        keys_file, argv = argv[1], argv[2:]
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    build, src_root = os.path.abspath(argv[0]), os.path.abspath(argv[1])
    files = [os.path.abspath(f) for f in argv[2:]]
    committed = set()
    if keys_file and os.path.exists(keys_file):
        with open(keys_file, encoding="utf-8") as f:
            committed = {line.strip() for line in f if line.strip()}
    cache = os.environ.get("LUMASLAM_TIDY_CACHE",
                           os.path.join(os.path.expanduser("~"), ".cache/lumaslam/clang-tidy"))
    os.makedirs(cache, exist_ok=True)
    with open(os.path.join(build, "compile_commands.json"), encoding="utf-8") as f:
        db = {os.path.abspath(os.path.join(e["directory"], e["file"])): e for e in json.load(f)}
    missing = [f for f in files if f not in db]
    if missing:
        print("clang-tidy: not in %s/compile_commands.json (not built by this preset?):" % build,
              file=sys.stderr)
        for f in missing:
            print("  " + os.path.relpath(f, src_root), file=sys.stderr)
        return 1
    digest = tidy_config_digest(src_root)
    jobs = max(1, min(2, os.cpu_count() or 1))
    with concurrent.futures.ThreadPoolExecutor(jobs) as pool:
        keys = dict(zip(files, pool.map(lambda f: key_of(db[f], src_root, digest), files)))
        todo = [f for f in files if keys[f] is None or
                (keys[f] not in committed and not os.path.exists(os.path.join(cache, keys[f])))]
        print("clang-tidy: %d of %d files changed since their last clean analysis"
              % (len(todo), len(files)))
        failed = 0
        for f, (rc, log) in zip(todo, pool.map(lambda f: run_tidy(build, f), todo)):
            findings = "warning:" in log or "error:" in log
            if rc != 0 or findings:
                failed += 1
                sys.stdout.write(log)
            elif keys[f] is not None:
                open(os.path.join(cache, keys[f]), "wb").close()
    if failed:
        print("clang-tidy: findings in %d files" % failed, file=sys.stderr)
        return 1
    if keys_file and all(k is not None for k in keys.values()):
        text = "".join(k + "\n" for k in sorted(set(keys.values())))
        old = open(keys_file, encoding="utf-8").read() if os.path.exists(keys_file) else None
        if text != old:
            tmp = keys_file + ".tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(tmp, keys_file)
            print("clang-tidy: %s updated (%d clean keys): commit it with the change"
                  % (os.path.relpath(keys_file, src_root), len(set(keys.values()))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
