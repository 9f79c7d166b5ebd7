#!/usr/bin/env bash
# Sanitizer stage of CI (issue 15):
#   asan: ASan + UBSan build in build-asan/ of the host-side tests (ctest label "host": data, io,
#         runtime, synth, trainer logic and checkpoints, the C API), then `ctest -L host`.
#   tsan: TSan build in build-tsan/ of the library and test_capi_threads only, run on the tiny
#         bundle that the asan stage wrote (the bundle is data; it needs no second writer).
# Any report fails the stage (-fno-sanitize-recover, halt_on_error). Suppressions live in
# scripts/sanitizers/*.supp, each entry with its reason; only PoCL's own findings are suppressed.
# Usage: scripts/sanitize.sh [asan] [tsan]   (default: both, in that order)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
stages=("$@")
[ ${#stages[@]} -eq 0 ] && stages=(asan tsan)

launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
# -O0 with line tables: reports keep file:line and the two library builds stay as cheap as they
# can (the host-side tests are light; the kernels run in PoCL, uninstrumented, either way).
flags="-O0 -g1 -DNDEBUG"
configure() {  # <dir> <sanitizers>
  cmake -S . -B "$1" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="$flags" \
    -DCMAKE_C_FLAGS_RELEASE="$flags" -DCOAMD_SANITIZE="$2" -DCOAMD_BUILD_BENCHMARKS=OFF \
    "${launcher[@]}" >"$1/configure.log" 2>&1 || { cat "$1/configure.log"; exit 1; }
}
supp=$root/scripts/sanitizers
jobs=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)  # nproc obeys both (this stage sets one to 1)
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"

for stage in "${stages[@]}"; do
  start=$(date +%s)
  case $stage in
    asan)
      mkdir -p build-asan
      configure build-asan address,undefined
      cmake --build build-asan -j "$jobs" --target host_tests >build-asan/build.log 2>&1 ||
        { tail -40 build-asan/build.log; exit 1; }
      built=$(date +%s)
      ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:detect_stack_use_after_return=1:strict_string_checks=1" \
      LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0" \
        ctest --test-dir build-asan -L host --output-on-failure
      echo "sanitize asan: ok (build $((built - start)) s, tests $(($(date +%s) - built)) s)"
      ;;
    tsan)
      bundle=build-asan/tests/capi-tiny-bundle
      [ -d $bundle ] || { echo "sanitize tsan: run the asan stage first (it writes $bundle)"; exit 1; }
      mkdir -p build-tsan
      configure build-tsan thread
      cmake --build build-tsan -j "$jobs" --target test_capi_threads >build-tsan/build.log 2>&1 ||
        { tail -40 build-tsan/build.log; exit 1; }
      built=$(date +%s)
      TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp" \
      POCL_CACHE_DIR=$root/build-tsan/pocl-cache \
        ./build-tsan/tests/test_capi_threads $bundle build-tsan/tests/test_capi_threads-out
      echo "sanitize tsan: ok (build $((built - start)) s, test $(($(date +%s) - built)) s)"
      ;;
    *) echo "unknown stage $stage (asan, tsan)"; exit 2 ;;
  esac
done
