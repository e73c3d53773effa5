#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds metro with its tests, runs them.
#   scripts/test.sh              the Release build in build/, every test
#   scripts/test.sh --sanitize   an ASan + UBSan build in build-san/, the suite's fast part
#                                (the long dragon and kill-everywhere runs left to Release)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
if [ "${1:-}" = --sanitize ]; then
  cmake -S . -B build-san -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMETRO_SANITIZE=ON -DMETRO_BUILD_BENCH=OFF -DMETRO_BUILD_TESTS=ON
  cmake --build build-san -j2
  # Any sanitizer report aborts its process (-fno-sanitize-recover), which fails its test.
  # (Distributed, metro under mpirun, is left to the Release build: the ranks run the
  # single process's code, which the rest of this suite covers under the sanitizers.)
  ctest --test-dir build-san -j2 --output-on-failure --timeout 900 \
    -E 'GroupAnswersEqualSingleQueries|VerifyAgreesWithEmbree|KilledRunsResume|Layering|Dragon|Distributed'
  exit 0
fi
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DMETRO_BUILD_TESTS=ON
cmake --build build -j2
ctest --test-dir build -j2 --output-on-failure --timeout 900
