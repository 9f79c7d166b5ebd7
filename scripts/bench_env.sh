# Sourced by the benchmark scripts: moves to the checkout, takes an optional build directory as
# the first argument (shifted off), checks that coamd_bench is built and gives PoCL one kernel
# cache per build directory. Sets $build, $bench and $cores, and defines in_peer_env.
cd "$(dirname "${BASH_SOURCE[0]}")/.."
build=build
if [[ $# -gt 0 && $1 != -* ]]; then build=$1; shift; fi
bench="$build/benchmarks/coamd_bench"
[[ -x $bench ]] || { echo "$(basename "$0"): $bench not found; build the coamd_bench target" >&2; exit 1; }
export POCL_CACHE_DIR="${POCL_CACHE_DIR:-$PWD/$build/pocl-cache}"
cores=$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)  # nproc obeys both

# Runs "${@:3}" in a peer's environment: OpenBLAS core type $1 ("caller": the caller's OpenBLAS
# variables as they are; "auto": OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset, so OpenBLAS detects
# the CPU; else OPENBLAS_CORETYPE=$1 with OPENBLAS_L2_SIZE unset) and $2 OpenBLAS threads.
in_peer_env() {
  local core=$1 threads=$2 vars=()
  shift 2
  if [[ $core != caller ]]; then
    vars=(-u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE)
    [[ $core != auto ]] && vars+=(OPENBLAS_CORETYPE="$core")
  fi
  env "${vars[@]}" OPENBLAS_NUM_THREADS="$threads" "$@"
}
