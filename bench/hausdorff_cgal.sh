#!/usr/bin/env bash
# metro's certified bound against CGAL 5.5's bounded_error_Hausdorff_distance
# (Sequential_tag) on dragon <-> res3 and bunny <-> res3, both sides, at 1e-4 and 1e-5 of
# the pivot's diagonal, one thread, in one run (docs/performance.md, "Certified bounds").
# Each time is the least of REPS (default 3) runs. metro's seconds are its side's (index
# build + sampling + bounds, reading aside), with
# bounds and with --no-bounds; CGAL's those of its distance call (reading aside). CGAL's
# estimate is within the error bound of the true distance: its interval [d - bound,
# d + bound] must meet metro's [max, upper].
#
#   bench/hausdorff_cgal.sh [BUILD_DIR]     (needs libcgal-dev and ../shared/datasets)
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-build}
cmake --build $B --target cgal_hausdorff -j2 > /dev/null
S=../shared/datasets
echo "# machine: $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p'); metro $($B/metro --version | head -1 | cut -d' ' -f2), $(date -u +%Y-%m-%d)"
echo -e "pair\tside\ttolerance\tmetro max\tmetro upper\tmetro s\tmetro s (no bounds)\tratio\tCGAL\tCGAL s\tmetro/CGAL\tintervals overlap"
REPS=${REPS:-3}  # each timing is the least of REPS runs (the machine is noisy)
side_json() {  # A B extra-args... -> the forward side's max, upper, least seconds
  for _ in $(seq $REPS); do
    $B/metro "$1" "$2" -t -q --threads 1 --json - --no-progress "${@:3}" 2>/dev/null |
      /usr/bin/python3 -c 'import json,sys; r=json.load(sys.stdin); f=r["forward"]; print(f["max"], f["upper"], r["timing"]["forward"]["seconds"])'
  done | sort -g -k3 | head -1
}
cgal() {  # A B bound -> distance, least seconds
  for _ in $(seq $REPS); do $B/bench/cgal_hausdorff "$@"; done | sort -g -k2 | head -1
}
for pair in "stanford_dragon/dragon_vrip.ply stanford_dragon/dragon_vrip_res3.ply dragon" \
            "stanford_bunny/reconstruction/bun_zipper.ply stanford_bunny/reconstruction/bun_zipper_res3.ply bunny"; do
  set -- $pair
  for side in forward backward; do
    A=$S/$1 R=$S/$2
    [ $side = backward ] && A=$S/$2 R=$S/$1
    diag=$($B/metro stats "$A" --json - | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["bbox_diagonal"])')
    read -r _ _ plain <<< "$(side_json "$A" "$R" --no-bounds)"
    for pct in 0.01 0.001; do
      read -r mx up sec <<< "$(side_json "$A" "$R" --bound-tolerance $pct)"
      abs=$(/usr/bin/python3 -c "print($pct / 100 * $diag)")
      read -r cg cgs <<< "$(cgal "$A" "$R" $abs)"
      /usr/bin/python3 -c "print('\t'.join(['$3', '$side', '%g' % ($pct / 100), '%.8g' % $mx, '%.8g' % $up, '%.3f' % $sec, '%.3f' % $plain, '%.2f' % ($sec / $plain), '%.8g' % $cg, '%.3f' % $cgs, '%.2f' % ($sec / $cgs), 'yes' if $cg - $abs <= $up and $mx <= $cg + $abs else 'NO']))"
    done
  done
done
