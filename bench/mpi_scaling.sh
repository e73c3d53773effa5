#!/usr/bin/env bash
# metro under mpirun against metro alone (docs/distributed.md, docs/performance.md "Under
# mpirun"): a generated shuffled scan against its 1/200 version, -s, 1 rank x 1 thread
# and R ranks x 1 thread, alternated REPS times in this one run (the machine is noisy),
# wall and peak RSS of every rank (/usr/bin/time -v around each process), the JSON
# reports compared (timing aside), and each rank's seconds and bytes exchanged.
#
#   bench/mpi_scaling.sh DIR FACES [RANKS [REPS [LIMIT]]]   e.g. bench/mpi_scaling.sh /work/ooc 20e6 2 2
#
# With RUN_FILE=1 every run writes a run file (-o, in DIR) too, and each rep compares the
# two run files' groups, attributes and datasets (scripts/run_file_diff.py; the command
# line aside, since the file names differ).
#
# Inputs are generated in DIR (never in the repository) and kept for later runs.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${B:-build}
dir=$1
n=$(printf '%.0f' "$2")
ranks=${3:-2} reps=${4:-2} limit=${5:-}
mkdir -p "$dir"
c=$((n / 200))
scan=$dir/scan_$n.ply coarse=$dir/coarse_$n.ply
if [ ! -s "$scan" ] || [ ! -s "$coarse" ]; then
  $B/metro_gen heightfield --faces "$n" --shuffle --coarse-faces "$c" --coarse "$coarse" -o "$scan" 2>/dev/null
fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
opts=(-s --threads 1 -q --no-progress --tmp-dir "$dir")
[ -n "$limit" ] && opts+=(--memory-limit "$limit")
secs() { awk -F': ' '/Elapsed/{split($2,t,":"); s=0; for(i=1;i<=length(t);i++) s=s*60+t[i]; print s}' "$1"; }
rss() { awk '/Maximum resident/{printf "%.0f\n", $6/1024}' "$1"; }
echo "| run | rep | wall s | peak RSS MB (each rank) | read s | forward s (index) | backward s (index) | chunks (each rank) | bytes sent (each rank) | of them sums / vertices / percentiles (rank 0) |"
echo "|---|---:|---:|---|---:|---:|---:|---|---|---|"
for rep in $(seq 1 "$reps"); do
  for np in 1 "$ranks"; do
    out=$dir/mpi_${n}_np${np}_$rep
    run=()
    [ "${RUN_FILE:-0}" = 1 ] && run=(-o "$out.h5") && rm -rf "$out.h5" "$out.h5.tmp"
    start=$(date +%s.%N)
    if [ "$np" = 1 ]; then
      /usr/bin/time -v -o "$out.0.time" $B/metro "$scan" "$coarse" "${opts[@]}" "${run[@]}" --json "$out.json" > /dev/null 2> "$out.err"
    else
      mpirun -q --oversubscribe -np "$np" bash -c \
        '/usr/bin/time -v -o "$0.$OMPI_COMM_WORLD_RANK.time" "$@"' "$out" \
        $B/metro "$scan" "$coarse" "${opts[@]}" "${run[@]}" --json "$out.json" > /dev/null 2> "$out.err"
    fi
    wall=$(echo "$(date +%s.%N) - $start" | bc)
    rs=$(for t in "$out".*.time; do rss "$t"; done | paste -sd/)
    read -r rd fw bw ch by st < <(/usr/bin/python3 - "$out.json" <<'EOF'
import json, sys
t = json.load(open(sys.argv[1]))["timing"]
r = t["ranks"]
f, b = t["forward"], t["backward"]
st = r[0].get("bytes_by_stage", {})
print("%.1f %.1f(%.1f) %.1f(%.1f) %s %s %s" % (t["read_seconds"], f["seconds"], f["index_seconds"], b["seconds"], b["index_seconds"],
      "/".join(str(x["chunks"]) for x in r), "/".join(str(x["bytes_sent"]) for x in r),
      "/".join(str(st.get(k, {}).get("sent", 0)) for k in ("sums", "vertices", "percentiles"))))
EOF
)
    printf '| %s rank(s) x 1 thread | %s | %.1f | %s | %s | %s | %s | %s | %s | %s |\n' "$np" "$rep" "$wall" "$rs" "$rd" "$fw" "$bw" "$ch" "$by" "$st"
  done
  /usr/bin/python3 - "$dir/mpi_${n}_np1_$rep.json" "$dir/mpi_${n}_np${ranks}_$rep.json" <<'EOF'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:])
for d in (a, b):
    d.pop("timing")
print("<!-- rep: reports %s -->" % ("the same" if a == b else "DIFFERENT"))
EOF
  if [ "${RUN_FILE:-0}" = 1 ]; then
    d=$(/usr/bin/python3 scripts/run_file_diff.py --ignore-attr command_line \
        "$dir/mpi_${n}_np1_$rep.h5" "$dir/mpi_${n}_np${ranks}_$rep.h5") && rc=0 || rc=$?
    case $rc in
      0) echo "<!-- rep: run files the same -->" ;;
      1) echo "<!-- rep: run files DIFFERENT: $d -->" ;;
      *) echo "<!-- rep: run files not compared (run_file_diff.py failed) -->" ;;
    esac
  fi
done
