#!/usr/bin/env bash
# Soak (issue 15): REQUESTS (default 1000) generation requests on one C API context and model of
# the tiny bundle, resident memory sampled every tenth of the run (tests/capi/test_capi_soak.c;
# ctest runs the same test with 100). Needs the build's test_capi_soak and make_tiny_bundle
# (cmake --build build --target capi_tests). Usage: scripts/soak.sh [REQUESTS] [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
requests=${1:-1000}
build=${2:-build}
bundle=$build/tests/capi-tiny-bundle
export POCL_CACHE_DIR=${POCL_CACHE_DIR:-$PWD/$build/pocl-cache} OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
[ -f "$bundle/generator.safetensors" ] || "$build/tests/make_tiny_bundle" "$bundle" 7 >/dev/null
start=$(date +%s)
"$build/tests/test_capi_soak" "$bundle" "$build/tests/soak-out" "$requests"
echo "soak: $requests requests in $(($(date +%s) - start)) s"
