#!/usr/bin/env bash
# The comparison benchmark of docs/performance.md: dragon_vrip -> dragon_vrip_res3 and back,
# 8,714,140 samples a side, metro (index build + sampling + queries, reading aside; best of
# three runs) against Open3D's RaycastingScene.compute_distance on the same points, one
# thread and all of them.
#
#   bench/dragon.sh [BUILD_DIR]      (default build; needs ../shared/datasets)
set -euo pipefail
cd "$(dirname "$0")/.."
B=${1:-build}
D=../shared/datasets/stanford_dragon
A=$D/dragon_vrip.ply R=$D/dragon_vrip_res3.ply
N=8714140
echo "# machine: $(nproc) cores, $(awk '/MemTotal/{printf "%.0f GiB", $2/1048576}' /proc/meminfo), $(lscpu | sed -n 's/^Model name: *//p')"
echo "# metro $($B/metro --version | head -1 | cut -d' ' -f2), $(date -u +%Y-%m-%d)"
echo -e "tool\tside\tthreads\tsamples\tseconds\tsamples/s\tfaces tested/sample"
for t in 1 2; do
  $B/bench/bench_sides $A $R -n $N --threads $t --reps 3 --tsv | while IFS=$'\t' read side th n sec idx sps tested; do
    echo -e "metro\t$side\t$th\t$n\t$sec\t$sps\t$tested"
  done
done
tmp=$(mktemp -d)
trap 'rm -rf $tmp' EXIT
$B/metro $A $R -s -n $N -o $tmp/dragon.h5 -q --no-progress > /dev/null
for t in 1 0; do
  for side in forward backward; do
    other=$R; [ $side = backward ] && other=$A
    if out=$(/usr/bin/python3 bench/peer_open3d.py $tmp/dragon.h5 $side $other $t 2>&1); then
      echo "$out" | awk -F'\t' -v t=$t '{printf "open3d\t%s\t%s\t%s\t%s\t%s\t(max |diff| %s)\n", $1, (t==0?"all":t), $3, $4, $5, $6}'
    else
      echo -e "open3d\t$side\t$( [ $t = 0 ] && echo all || echo $t )\t-\tfailed: $(echo "$out" | tail -1 | cut -c1-120)"
    fi
  done
done
