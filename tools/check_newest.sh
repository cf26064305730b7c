#!/usr/bin/env bash
# Do the newest releases still work? Builds a temporary venv WITHOUT constraints.txt and WITHOUT
# the upper bounds of pyproject.toml (every requirement, runtime and all extras, at the newest
# release the index serves), installs the project into it, runs the fast tests and prints which
# versions differ from constraints.txt and whether the tests passed. Exit status: the tests'.
#
#   tools/check_newest.sh                      # the fast tests (all but tests/cli/test_demo.py, test_pipeline.py)
#   tools/check_newest.sh tests/cli/test_rerun_log.py -x    # arguments go to pytest instead
#
# A failure here means the next release series breaks the project: fix the code (or keep the
# bound), then widen the bound in pyproject.toml and run tools/update_constraints.sh.
set -uo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
export PIP_DISABLE_PIP_VERSION_CHECK=1 MPLBACKEND=Agg
TMP="$(mktemp -d "${TMPDIR:-/tmp}/trajsig-newest.XXXXXX")"
trap 'rm -rf "$TMP"' EXIT

mapfile -t REQS < <(python3 "$ROOT/tools/_deps.py" unbounded) || exit 2
start=$(date +%s)
python3 -m venv "$TMP/venv" || exit 2
"$TMP/venv/bin/pip" install -q --no-cache-dir --upgrade "${REQS[@]}" || { echo "check_newest: install of the newest releases FAILED"; exit 2; }
# The project itself, without letting pip re-apply its bounds.
"$TMP/venv/bin/pip" install -q --no-deps -e "$ROOT" || { echo "check_newest: install of the project FAILED"; exit 2; }

"$TMP/venv/bin/pip" freeze --exclude-editable --exclude pip --exclude setuptools --exclude wheel > "$TMP/newest.txt"
echo "check_newest: versions newer than constraints.txt:"
"$TMP/venv/bin/python" - "$ROOT/constraints.txt" "$TMP/newest.txt" <<'PY'
import re
import sys
def read(p):
    out = {}
    for line in open(p, encoding="utf-8"):
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, ver = line.split("==", 1)
            out[re.sub(r"[-_.]+", "-", name).lower()] = ver.strip()
    return out
pinned, newest = read(sys.argv[1]), read(sys.argv[2])
diff = [(n, pinned.get(n, "-"), v) for n, v in sorted(newest.items()) if pinned.get(n) != v]
for n, a, b in diff:
    print(f"  {n:28s} {a:>14s} -> {b}")
if not diff:
    print("  (none: constraints.txt is the newest)")
PY

# The fast tests: everything but the two end-to-end files (demo and pipeline, ~2 min on 2 cores);
# the Rerun API is exercised by tests/cli/test_rerun_log.py.
FAST=(-q -n 2 -m "not slow" -p no:cacheprovider --ignore=tests/cli/test_demo.py --ignore=tests/cli/test_pipeline.py)
if [ "$#" -gt 0 ]; then ARGS=("$@"); else ARGS=("${FAST[@]}"); fi
cd "$ROOT"
"$TMP/venv/bin/python" -m pytest "${ARGS[@]}" > "$TMP/pytest.log" 2>&1
rc=$?
tail -n 15 "$TMP/pytest.log"
summary="$(tail -n 1 "$TMP/pytest.log")"
if [ "$rc" -eq 0 ]; then verdict=PASSED; else verdict=FAILED; fi
echo "check_newest: $verdict with the newest releases ($summary; $(( $(date +%s) - start )) s, install included)"
exit "$rc"
