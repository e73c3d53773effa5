#!/usr/bin/env bash
# Installs the Debian 12 packages that metro's build, tests and benchmarks need.
# Idempotent: packages already present are left alone, and apt is not touched at all
# when everything is installed. Runs apt-get through sudo when not root.
#
#   scripts/install-deps.sh          build + test dependencies
#   scripts/install-deps.sh --bench  also the peers and tools of bench/ (Open3D is
#                                    already a test dependency; adds hyperfine, time)
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ccache pkg-config git
  # libraries metro links
  libembree-dev libopenvdb-dev libhdf5-dev libboost-program-options-dev
  libtbb-dev libpng-dev zlib1g-dev
  # three.js r111, embedded in the HTML report at build time
  libjs-three
  # what OpenVDB's CMake module asks for
  libboost-iostreams-dev libblosc-dev
  # mpirun -np N metro (docs/distributed.md): Open MPI, and parallel HDF5 for the run
  # file written by every rank (the serial libhdf5-dev stays the one CMake finds)
  openmpi-bin libopenmpi-dev libhdf5-openmpi-dev
  # tests: GoogleTest, the HDF5 command-line tools, h5py and Open3D for the
  # end-to-end checks of run files and textured outputs
  libgtest-dev hdf5-tools python3 python3-numpy python3-h5py python3-open3d
  # the HTML report's tests: headless Chromium (WebGL by SwiftShader)
  chromium
  # /usr/bin/time -v for peak RSS
  time
  # scripts/fuzz.sh: clang and its libFuzzer runtime
  clang libclang-rt-14-dev
)
if [[ "${1:-}" == "--bench" ]]; then
  packages+=(hyperfine)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
