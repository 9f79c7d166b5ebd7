#!/usr/bin/env bash
# Installs what is missing (Debian 12 packages), then configures and builds coamd in Release
# into ./build. Safe to re-run: apt and cmake only do what is not done yet.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake git pkg-config
          pocl-opencl-icd ocl-icd-opencl-dev opencl-clhpp-headers opencl-headers clinfo
          libclblast-dev libeigen3-dev libcli11-dev nlohmann-json3-dev
          libgtest-dev libbenchmark-dev libopenblas-dev
          libcairo2-dev libgif-dev fonts-dejavu-core
          python3-numpy python3-pip python3-setuptools  # the Python binding's tests and its pip install (python/)
          libopenmpi-dev openmpi-bin  # data-parallel training (mpirun -np N coamd train)
          clang-15)  # libFuzzer + ASan/UBSan runtimes (libclang-common-15-dev) for scripts/fuzz.sh
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
jobs=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)  # nproc obeys both
cmake --build build -j "$jobs"
