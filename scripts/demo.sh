#!/usr/bin/env bash
# The main job on the default dataset: installs what is missing, builds metro, generates a
# synthetic range scan (400k triangles, shuffled vertex order) and a coarse version of the
# same surface, and prints the Metro report of the two, both ways.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2 --target metro metro_gen
mkdir -p build/demo
build/metro_gen heightfield --faces 400000 --shuffle --coarse-faces 20000 \
  --coarse build/demo/coarse.ply -o build/demo/scan.ply
build/metro build/demo/scan.ply build/demo/coarse.ply -s -v --verify 10000 \
  --json build/demo/report.json --color build/demo/scan_error.ply --html build/demo/report.html
echo "report: build/demo/report.json  coloured scan: build/demo/scan_error.ply  web page: build/demo/report.html"
