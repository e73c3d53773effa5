#!/usr/bin/env bash
# Out-of-core benchmarks of docs/performance.md: generated height-field scans against
# coarse versions of the same surface (1/200 of the faces), -s, time and peak RSS
# (/usr/bin/time -v) under a memory limit far below the inputs' size.
#
#   bench/out_of_core.sh DIR LIMIT FACES...     e.g.  bench/out_of_core.sh /work/ooc 1G 10e6 50e6 200e6
#
# ORDER=shuffled (the default: `metro_gen --shuffle`, vertices in a pseudo-random order, so
# that every face refers to vertices all over the file) or ORDER=generator (the same
# surface with its vertices in grid order, as scanners and reconstructions write them).
# Inputs are generated in DIR (never in the repository) and kept for later runs; each run
# writes DIR/N.ORDER.json and DIR/N.ORDER.time. Besides the totals, a second table gives
# the scan's ingest by stage (`timing.ingest.a` of the JSON report) and the scratch peak.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${B:-build}
ORDER=${ORDER:-shuffled}
dir=$1 limit=$2
shift 2
mkdir -p "$dir"
rows=()
echo "| faces | order | scan size | coarse faces | --memory-limit | wall s | µs per scan face | user + sys s | peak RSS MB | samples (fwd + bwd) |"
echo "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"
for f in "$@"; do
  n=$(printf '%.0f' "$f")
  c=$((n / 200))
  scan=$dir/scan_$n.ply coarse=$dir/coarse_$n.ply
  if [ ! -s "$scan" ] || [ ! -s "$coarse" ]; then
    $B/metro_gen heightfield --faces "$n" --shuffle --coarse-faces "$c" --coarse "$coarse" -o "$scan" 2>/dev/null
  fi
  if [ "$ORDER" = generator ]; then
    scan=$dir/ord_$n.ply
    [ -s "$scan" ] || $B/metro_gen heightfield --faces "$n" -o "$scan" 2>/dev/null
  fi
  out=$dir/$n.$ORDER
  /usr/bin/time -v -o "$out.time" $B/metro "$scan" "$coarse" -s --memory-limit "$limit" --tmp-dir "$dir" \
    --json "$out.json" -q --no-progress > /dev/null
  wall=$(awk -F': ' '/Elapsed/{split($2,t,":"); s=0; for(i=1;i<=length(t);i++) s=s*60+t[i]; print s}' "$out.time")
  cpu=$(awk -F': ' '/User time/{u=$2} /System time/{s=$2} END{printf "%.0f + %.0f", u, s}' "$out.time")
  rss=$(awk '/Maximum resident/{printf "%.0f", $6/1024}' "$out.time")
  read fa fb ns <<< "$(/usr/bin/python3 -c "import json;d=json.load(open('$out.json'));print(d['meshes'][0]['faces'], d['meshes'][1]['faces'], d['forward']['samples']+d['backward']['samples'])")"
  size=$(du -h "$scan" | cut -f1)
  echo "| $fa | $ORDER | $size | $fb | $limit | $wall | $(/usr/bin/python3 -c "print(f'{$wall/$fa*1e6:.2f}')") | $cpu | $rss | $ns |"
  rows+=("$(/usr/bin/python3 -c "
import json
d = json.load(open('$out.json'))
t = d['timing']; a = t['ingest']['a']
print(f\"| {d['meshes'][0]['faces']} | $ORDER | {t['read_seconds']:.1f} | {a['decode']:.1f}, {a['dereference']:.1f}, {a['faces']:.1f}, {a['edges']:.1f}, {a['components']:.1f}, {a['store']:.1f} | {a['corners_in_window']:,} | {t['forward']['seconds']:.1f} | {t['backward']['seconds']:.1f} | {t['scratch_peak_bytes'] / 1e9:.2f} |\")")")
done
echo
echo "| faces | order | ingest s (both meshes) | the scan's decode, dereference, faces, edges, components, store s | corners in the window | forward s | backward s | scratch peak GB |"
echo "|---:|---|---:|---|---:|---:|---:|---:|"
printf '%s\n' "${rows[@]}"
