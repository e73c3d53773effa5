#!/usr/bin/env bash
# --feature-edges' cost (docs/algorithms.md "Feature edges", docs/performance.md): the
# dragon against res3 (-s, crease 30 and 60), and a generated scan against its 1/40 version
# with every edge a feature (-a 0) under a small budget, so that the scan's edges (6 M at
# 4 M faces) are out of core; each run with and without --feature-edges, alternated REPS
# times in this one run (the machine is noisy): wall, peak RSS (/usr/bin/time -v), the
# sides' feature seconds, and whether the feature figures are the same bits as with a
# budget that holds everything.
#
#   bench/feature_edges.sh DIR [FACES [LIMIT [REPS]]]   e.g. bench/feature_edges.sh /tmp/fe 4e6 128M 2
#
# The scan is generated in DIR (never in the repository) and kept for later runs.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${B:-build}
D=${DATASETS:-../shared/datasets}
dir=$1
n=$(printf '%.0f' "${2:-4e6}")
limit=${3:-128M} reps=${4:-2}
mkdir -p "$dir"
scan=$dir/scan_$n.ply coarse=$dir/coarse_$n.ply
if [ ! -s "$scan" ] || [ ! -s "$coarse" ]; then
  $B/metro_gen heightfield --faces "$n" --noise 0.001 --shuffle --coarse-faces $((n / 40)) --coarse "$coarse" \
    -o "$scan" 2>/dev/null
fi
secs() { awk -F': ' '/Elapsed/{split($2,t,":"); s=0; for(i=1;i<=length(t);i++) s=s*60+t[i]; print s}' "$1"; }
rss() { awk '/Maximum resident/{printf "%.0f\n", $6/1024}' "$1"; }
feat() { /usr/bin/python3 -c "
import json,sys; d=json.load(open(sys.argv[1])); t=d['timing']
print('%.2f / %.2f' % (t['forward'].get('feature_seconds', 0), t['backward'].get('feature_seconds', 0)))" "$1"; }
figures() { /usr/bin/python3 -c "import json,sys; print(json.dumps(json.load(open(sys.argv[1]))['feature_edges']))" "$1"; }
run() {  # name, json, args...
  local name=$1 json=$2
  shift 2
  /usr/bin/time -v -o "$dir/fe.time" $B/metro "$@" -t -q --no-progress --json "$json" > /dev/null 2> "$dir/fe.err" ||
    { cat "$dir/fe.err"; exit 1; }
  echo "| $name | $rep | $(secs "$dir/fe.time") | $(rss "$dir/fe.time") | $(feat "$json") |"
}
echo "| run | rep | wall s | peak RSS MB | feature s (forward / backward) |"
echo "|---|---:|---:|---:|---|"
dragon=("$D/stanford_dragon/dragon_vrip.ply" "$D/stanford_dragon/dragon_vrip_res3.ply" -s)
for rep in $(seq 1 "$reps"); do
  run "dragon -s" "$dir/d.json" "${dragon[@]}"
  run "dragon -s --feature-edges" "$dir/d30.json" "${dragon[@]}" --feature-edges
  run "dragon -s --feature-edges -a 60" "$dir/d60.json" "${dragon[@]}" --feature-edges -a 60
  run "$n-face scan -s -a 0, $limit" "$dir/s.json" "$scan" "$coarse" -s -a 0 --memory-limit "$limit" --tmp-dir "$dir"
  run "$n-face scan -s -a 0 --feature-edges, $limit" "$dir/s0.json" "$scan" "$coarse" -s -a 0 --feature-edges \
    --memory-limit "$limit" --tmp-dir "$dir"
done
run "$n-face scan -s -a 0 --feature-edges, 4G" "$dir/s4.json" "$scan" "$coarse" -s -a 0 --feature-edges \
  --memory-limit 4G --tmp-dir "$dir"
[ "$(figures "$dir/s0.json")" = "$(figures "$dir/s4.json")" ] && echo "feature figures under $limit and 4G: the same bits" ||
  { echo "feature figures differ between $limit and 4G"; exit 1; }
echo "dragon, -a 30: $(figures "$dir/d30.json")"
