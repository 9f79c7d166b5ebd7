# Sourced by the benchmark scripts: moves to the checkout, takes an optional build directory as
# the first argument (shifted off), checks that coamd_bench is built and gives PoCL one kernel
# cache per build directory. Sets $build and $bench.
cd "$(dirname "${BASH_SOURCE[0]}")/.."
build=build
if [[ $# -gt 0 && $1 != -* ]]; then build=$1; shift; fi
bench="$build/benchmarks/coamd_bench"
[[ -x $bench ]] || { echo "$(basename "$0"): $bench not found; build the coamd_bench target" >&2; exit 1; }
export POCL_CACHE_DIR="${POCL_CACHE_DIR:-$PWD/$build/pocl-cache}"
