#!/usr/bin/env bash
# The README's two commands, in order, as a newcomer runs them: a fresh clone
# and a fresh venv, the first command's (non-editable) install and a run that
# compiles the numba kernels, then the second command (editable install, the
# test suite), which must pass with 0 failures.
#
# Why: a numba cache once written into site-packages/gmdh_sklearn/ survived the
# switch to the editable install (pip's RECORD does not list it) and, as an
# empty namespace package, shadowed the editable install in every subprocess.
# The plain editable install of .ci/run cannot see that.
#
# Usage: .ci/readme_sequence.sh  (runs on the committed state: it clones HEAD;
# pip needs PyPI or a wheel cache). About 7 min on 2 busy cores, most of it the
# test suite.
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
WORK=$(mktemp -d "${TMPDIR:-/tmp}/gmdh-readme.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
# numba's and matplotlib's user caches go to the throw-away folder (pip's does
# not: downloads stay cached), so each run starts cold and leaves nothing.
RUN_ENV=(env "XDG_CACHE_HOME=$WORK/cache" "MPLBACKEND=Agg")

SECONDS=0
git clone -q "$REPO" "$WORK/clone"
python3 -m venv "$WORK/venv"
BIN="$WORK/venv/bin"
cd "$WORK/clone"

echo "== README command 1: pip install \".[plot]\", then a run that compiles"
"$BIN/python" -m pip install -q ".[plot]"
# The README runs the whole benchmark; a quick subset compiles the same
# kernels (actuator, dynamic neurons) and writes their cache just the same.
# From outside the clone, so the installed copy is the one imported.
if ! (cd "$WORK" && "${RUN_ENV[@]}" "$BIN/gmdh-damadics" --quick --scenarios f18B \
        --no-figures --quiet --out "$WORK/report" > "$WORK/run.log" 2>&1); then
    cat "$WORK/run.log" >&2
    exit 1
fi
tail -n 1 "$WORK/run.log"

echo "== README command 2: pip install -e \".[test]\", then pytest"
"$BIN/python" -m pip install -q -e ".[test]"
SITE=$("$BIN/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
status=0
if [ -e "$SITE/gmdh_sklearn" ]; then
    echo "FAIL: the non-editable install left $SITE/gmdh_sklearn behind:" >&2
    find "$SITE/gmdh_sklearn" -type f | head -n 5 >&2
    status=1
fi
"${RUN_ENV[@]}" "$BIN/python" -m pytest -q -p no:cacheprovider || status=$?
echo "== README sequence: exit status $status after ${SECONDS} s"
exit "$status"
