#!/bin/bash
# Two metro binaries on one command, alternated, so that the machine's drift (its page
# cache, a neighbour's load) falls on both alike:
#
#   bench/alternate.sh OLD_METRO NEW_METRO OUTDIR [RUNS] -- METRO_ARGS...
#
# RUNS rounds (default 2) of OLD then NEW, each with a fresh --tmp-dir under OUTDIR, its
# report in OUTDIR/{old,new}.N.json and `/usr/bin/time` in OUTDIR/{old,new}.N.time. Prints
# a line a run: binary, round, exit code, wall s, user s, sys s, peak RSS KB, and, when
# the other mesh was in bricks, the bricks' build (timing.backward.index_seconds). What the A/B
# figures of docs/performance.md are measured with.
set -eu
OLD=$(realpath "$1") NEW=$(realpath "$2") OUT=$3
shift 3
RUNS=2
if [ "${1:-}" != "--" ]; then RUNS=$1; shift; fi
[ "${1:-}" = "--" ] || { echo "usage: $0 OLD NEW OUTDIR [RUNS] -- METRO_ARGS..." >&2; exit 1; }
shift
mkdir -p "$OUT"
for i in $(seq 1 "$RUNS"); do
  for which in old new; do
    bin=$OLD
    [ "$which" = new ] && bin=$NEW
    tmp=$(mktemp -d "$OUT/tmp.XXXXXX")
    rc=0
    /usr/bin/time -f "%e %U %S %M" -o "$OUT/$which.$i.time" \
      "$bin" "$@" --tmp-dir "$tmp" --json "$OUT/$which.$i.json" -q > "$OUT/$which.$i.txt" 2> "$OUT/$which.$i.err" || rc=$?
    rm -rf "$tmp"
    bricks=$(python3 -c "
import json, sys
try:
  b = json.load(open(sys.argv[1]))['timing']['backward']
  print(round(b['index_seconds'], 2) if b.get('bricks') else '')
except Exception:
  print('')" "$OUT/$which.$i.json")
    echo "$which $i $rc $(tail -1 "$OUT/$which.$i.time") $bricks"
  done
done
