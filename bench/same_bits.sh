#!/bin/bash
# Same bits: two metro binaries give the same reports on the real scans.
#
#   bench/same_bits.sh OLD_METRO NEW_METRO [DATASETS]
#
# dragon <-> res3, bunny <-> res3 and dragon <-> res2 with -s under 4G, 64M and 32M
# (JSON without timing, version, file and peak_rss_bytes; the text without its timing
# lines; exit code), then `metro stats` of every mesh of DATASETS (default
# ../shared/datasets) under 4G and 32M (JSON, stderr, exit code). Prints each difference
# and a count; exits 1 if there is one. What a change that must not move a result bit is
# checked with (docs/performance.md).
set -u
OLD=$(realpath "$1") NEW=$(realpath "$2")
DS=$(realpath "${3:-../shared/datasets}")
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
cd "$W" || exit 2
strip() {
  python3 -c "
import json, sys
def s(x):
  if isinstance(x, dict):
    return {k: s(v) for k, v in x.items() if k not in ('timing', 'version', 'file', 'peak_rss_bytes')}
  if isinstance(x, list):
    return [s(v) for v in x]
  return x
print(json.dumps(s(json.load(open(sys.argv[1]))), sort_keys=True))" "$1"
}
untimed() { grep -v "^metro 0\|seconds\|Elapsed\|time" "$1"; }
fails=0 n=0
B=$DS/stanford_bunny/reconstruction D=$DS/stanford_dragon
for pair in "$D/dragon_vrip.ply $D/dragon_vrip_res3.ply" "$B/bun_zipper.ply $B/bun_zipper_res3.ply" \
            "$D/dragon_vrip.ply $D/dragon_vrip_res2.ply"; do
  for mem in 4G 64M 32M; do
    # shellcheck disable=SC2086
    "$OLD" $pair -s --memory-limit $mem --json o.json > o.txt 2> o.err; oc=$?
    # shellcheck disable=SC2086
    "$NEW" $pair -s --memory-limit $mem --json n.json > n.txt 2> n.err; nc=$?
    n=$((n + 1))
    if [ $oc != $nc ] || [ "$(strip o.json)" != "$(strip n.json)" ] || ! diff -q <(untimed o.txt) <(untimed n.txt) > /dev/null; then
      echo "DIFF: $pair $mem"
      fails=$((fails + 1))
    fi
  done
done
while IFS= read -r f; do
  for mem in 4G 32M; do
    "$OLD" stats "$f" --memory-limit $mem --json o.json > /dev/null 2> o.err; oc=$?
    "$NEW" stats "$f" --memory-limit $mem --json n.json > /dev/null 2> n.err; nc=$?
    n=$((n + 1))
    if [ $oc != $nc ] || ! cmp -s o.json n.json || ! cmp -s o.err n.err; then
      echo "DIFF: stats $f $mem"
      fails=$((fails + 1))
    fi
  done
done < <(find "$DS" -type f \( -name "*.ply" -o -name "*.off" -o -name "*.obj" -o -name "*.stl" \) | sort)
echo "compares $n, differences $fails"
[ $fails = 0 ]
