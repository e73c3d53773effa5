#!/usr/bin/env bash
# Builds the libFuzzer harnesses (fuzz/, clang, ASan + UBSan) in build-fuzz/ and runs
# each for its share of SECONDS, one after the other, on a seed corpus made of
# tests/fixtures, small valid meshes of every format, metro_gen's outputs and a small
# run file. Any crash, sanitizer report, leak, hang past 10 s or RSS past 2 GB fails the
# script; its input is left in build-fuzz/findings/ (turn it into a fixture).
#
#   scripts/fuzz.sh SECONDS        e.g. scripts/fuzz.sh 1800 (30 min in all); CI: 60 each
#   scripts/fuzz.sh --each SECONDS every harness SECONDS
# Prints, per harness, the executions per second and the coverage (libFuzzer's "cov:"
# edges and "ft:" features) at the end of its run.
set -euo pipefail
cd "$(dirname "$0")/.."
each=0
if [ "${1:-}" = --each ]; then each=1; shift; fi
total=${1:?usage: scripts/fuzz.sh [--each] SECONDS}
scripts/install-deps.sh > /dev/null
# (Without MPI: the readers need none, and CI thereby builds metro's cluster-of-one path.)
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMETRO_FUZZ=ON \
  -DMETRO_BUILD_TESTS=OFF -DMETRO_BUILD_BENCH=OFF -DMETRO_MPI=OFF > /dev/null
cmake --build build-fuzz -j2 > /dev/null
F=build-fuzz/fuzz
harnesses=(ply off obj stl iv raw detect run_file)
per=$total
((each)) || per=$((total / ${#harnesses[@]}))
((per >= 1)) || per=1

# The seed corpus.
seeds=build-fuzz/seeds
rm -rf "$seeds" build-fuzz/corpus
mkdir -p "$seeds"/{mesh,run} build-fuzz/findings
cp tests/fixtures/bad/* "$seeds/mesh/"
printf 'OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n4 0 2 3 1\n' > "$seeds/mesh/square.off"
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1/1 3/3/3 4//4\n' > "$seeds/mesh/square.obj"
printf 'solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid s\n' \
  > "$seeds/mesh/tri.stl"
printf '#Inventor V2.1 ascii\nSeparator { Coordinate3 { point [ 0 0 0, 1 0 0, 1 1 0 ] }\nIndexedFaceSet { coordIndex [ 0, 1, 2, -1 ] } }\n' \
  > "$seeds/mesh/tri.iv"
printf '0 0 0 1 0 0 1 1 0\n0 0 0 1 1 0 0 1 0\n' > "$seeds/mesh/square.raw"
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' \
  > "$seeds/mesh/tri.ply"
# A range image (a range_grid element, triangulated by the reader).
printf 'ply\nformat ascii 1.0\nobj_info num_cols 3\nobj_info num_rows 2\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nelement range_grid 6\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n2 0 0\n0 1 0\n1 1 0\n1 0\n1 1\n1 2\n1 3\n1 4\n0\n' \
  > "$seeds/mesh/grid.ply"
build-fuzz/metro_gen plane --faces 32 -o "$seeds/mesh/plane.ply" > /dev/null
build-fuzz/metro_gen sphere --faces 64 --ascii -o "$seeds/mesh/sphere_ascii.ply" > /dev/null
build-fuzz/metro_gen heightfield --faces 50 --shuffle -o "$seeds/mesh/hf.ply" > /dev/null
# A small run file (the Release build's metro if there is one, else none: the harness
# still starts from the mesh seeds' bytes).
if [ -x build/metro ]; then
  build/metro "$seeds/mesh/plane.ply" "$seeds/mesh/hf.ply" -n 200 -s -q -o "$seeds/run/run.h5" > /dev/null 2>&1 || true
fi
cp "$seeds/mesh/tri.ply" tests/fixtures/bad_runs/* "$seeds/run/"

status=0
printf '%-10s %10s %12s %8s %8s %s\n' harness seconds execs/s cov ft result
for h in "${harnesses[@]}"; do
  corpus=build-fuzz/corpus/$h
  mkdir -p "$corpus"
  src=$seeds/mesh max_len=65536
  [ $h = run_file ] && src=$seeds/run max_len=262144  # (the seed run file is about 150 KB)
  log=build-fuzz/fuzz_$h.log
  set +e
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp \
    $F/fuzz_$h "$corpus" "$src" -max_total_time=$per -timeout=10 -rss_limit_mb=2048 -max_len=$max_len \
      -artifact_prefix=build-fuzz/findings/${h}- -print_final_stats=1 > "$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+.*(DONE|pulse|NEW|REDUCE)' "$log" | tail -1)
  cov=$(sed -n 's/.*cov: \([0-9]*\).*/\1/p' <<< "$last")
  ft=$(sed -n 's/.*ft: \([0-9]*\).*/\1/p' <<< "$last")
  eps=$(( ${execs:-0} / per ))
  if [ $rc -eq 0 ]; then result=ok; else result="FAILED (exit $rc, see $log)"; status=1; fi
  printf '%-10s %10s %12s %8s %8s %s\n' "$h" "$per" "$eps" "${cov:-?}" "${ft:-?}" "$result"
done
exit $status
