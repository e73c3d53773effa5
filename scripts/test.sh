#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds metro with its tests, runs them.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMETRO_BUILD_TESTS=ON
cmake --build build -j2
ctest --test-dir build -j2 --output-on-failure --timeout 900
