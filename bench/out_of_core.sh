#!/usr/bin/env bash
# Out-of-core benchmarks of docs/performance.md: generated height-field scans (vertex order
# shuffled) against coarse versions of the same surface (1/200 of the faces), -s, time and
# peak RSS (/usr/bin/time -v) under a memory limit far below the inputs' size.
#
#   bench/out_of_core.sh DIR LIMIT FACES...     e.g.  bench/out_of_core.sh /work/ooc 1G 10e6 50e6 200e6
#
# Inputs are generated in DIR (never in the repository) and kept for later runs; each run
# writes DIR/N.json and DIR/N.time.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${B:-build}
dir=$1 limit=$2
shift 2
mkdir -p "$dir"
echo "| faces | scan size | coarse faces | --memory-limit | wall s | faces/s (scan) | peak RSS MB | samples (fwd + bwd) |"
echo "|---:|---:|---:|---:|---:|---:|---:|---:|"
for f in "$@"; do
  n=$(printf '%.0f' "$f")
  c=$((n / 200))
  scan=$dir/scan_$n.ply coarse=$dir/coarse_$n.ply
  if [ ! -s "$scan" ] || [ ! -s "$coarse" ]; then
    $B/metro_gen heightfield --faces "$n" --shuffle --coarse-faces "$c" --coarse "$coarse" -o "$scan" 2>/dev/null
  fi
  /usr/bin/time -v -o "$dir/$n.time" $B/metro "$scan" "$coarse" -s --memory-limit "$limit" --tmp-dir "$dir" \
    --json "$dir/$n.json" -q --no-progress > /dev/null
  wall=$(awk -F': ' '/Elapsed/{split($2,t,":"); s=0; for(i=1;i<=length(t);i++) s=s*60+t[i]; print s}' "$dir/$n.time")
  rss=$(awk '/Maximum resident/{printf "%.0f", $6/1024}' "$dir/$n.time")
  faces=$(python3 -c "import json;d=json.load(open('$dir/$n.json'));print(d['meshes'][0]['faces'], d['meshes'][1]['faces'], d['forward']['samples']+d['backward']['samples'])")
  read fa fb ns <<< "$faces"
  size=$(du -h "$scan" | cut -f1)
  echo "| $fa | $size | $fb | $limit | $wall | $(python3 -c "print(f'{$fa/$wall:.3g}')") | $rss | $ns |"
done
