#!/usr/bin/env bash
# Builds the libFuzzer harnesses (fuzz/: every parser, ASan + UBSan, clang-15) into build-fuzz/
# and runs each for FUZZ_SECONDS (default 25) on its seed corpus fuzz/corpus/<name>/ plus what
# earlier runs found (build-fuzz/corpus/<name>/, not committed). A crash, leak, timeout or
# sanitizer report fails the run; the input is left in build-fuzz/artifacts/ (turn it into a
# regression test). FUZZ_RUNS stops each one after that many executions instead.
# Usage: scripts/fuzz.sh [--seeds] [name ...]   (--seeds rewrites the seed corpora first)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${FUZZ_SECONDS:-25}
runs=${FUZZ_RUNS:--1}
all=(npy bvh joint_map safetensors captions glove labels clblast_tuning)
seeds=0
if [ "${1:-}" = "--seeds" ]; then seeds=1; shift; fi
names=("$@")
[ ${#names[@]} -eq 0 ] && names=("${all[@]}")

jobs=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)  # nproc obeys both
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
CC=clang-15 CXX=clang++-15 cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Release -DCOAMD_FUZZ=ON \
  -DCOAMD_BUILD_TESTS=OFF -DCOAMD_BUILD_BENCHMARKS=OFF "${launcher[@]}" >/dev/null
cmake --build build-fuzz -j "$jobs" --target fuzzers fuzz_make_seeds >/dev/null
if [ $seeds -eq 1 ]; then ./build-fuzz/fuzz/fuzz_make_seeds fuzz/corpus .; fi

mkdir -p build-fuzz/artifacts
status=0
for name in "${names[@]}"; do
  mkdir -p "build-fuzz/corpus/$name"
  start=$(date +%s)
  if ./build-fuzz/fuzz/fuzz_"$name" "build-fuzz/corpus/$name" "fuzz/corpus/$name" -max_total_time="$seconds" -runs="$runs" \
       -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 -artifact_prefix="build-fuzz/artifacts/$name-" \
       >"build-fuzz/fuzz_$name.log" 2>&1; then
    done_runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "build-fuzz/fuzz_$name.log" | grep -o '[0-9]*$' || echo "?")
    echo "fuzz $name: ok, $done_runs executions in $(($(date +%s) - start)) s"
  else
    echo "fuzz $name: FAILED (build-fuzz/fuzz_$name.log):"
    grep -E 'ERROR|runtime error|invariant|SUMMARY|Test unit written' "build-fuzz/fuzz_$name.log" | head -5
    status=1
  fi
done
exit $status
