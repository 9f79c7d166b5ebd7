#!/usr/bin/env bash
# Runs the benchmarks (benchmarks/, binary coamd_bench) and prints one table: each coamd result
# beside its peer (OpenBLAS) and the machine's ceilings measured in the same run (FMA peak for
# GFLOP/s, STREAM triad for GB/s). ratio = peer time / coamd time (> 1: coamd is faster). With
# repetitions, each row shows the best one. Without a --benchmark_filter, and with PyTorch
# installed, the end-to-end stages are timed against it by bench_e2e.sh and its table follows, so
# that one command prints every comparison.
#   scripts/bench.sh [build-dir] [coamd_bench flags, e.g. --benchmark_filter=gemm --benchmark_repetitions=3]
# The OpenBLAS peer uses OPENBLAS_NUM_THREADS (default: every core, like PoCL).
set -euo pipefail
source "$(dirname "$0")/bench_env.sh"
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-$(nproc)}"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
json="$build/bench.json"
# The ceilings are always measured, whatever the filter selects.
"$bench" --benchmark_filter='^ceiling/' --benchmark_out="$build/bench-ceiling.json" \
  --benchmark_out_format=json >/dev/null
filter=()
if [[ " $* " != *" --benchmark_filter="* ]] && /usr/bin/python3 -c 'import torch' 2>/dev/null; then
  filter=(--benchmark_filter='-^e2e_')  # timed beside the peer below instead
fi
"$bench" --benchmark_out="$json" --benchmark_out_format=json "${filter[@]}" "$@" >&2
/usr/bin/python3 - "$build/bench-ceiling.json" "$json" "$OPENBLAS_NUM_THREADS" <<'PY'
import json, sys
from collections import OrderedDict

def best_runs(path):
    """name -> (op, shape, impl, ms, gflops, gbs), keeping the fastest repetition."""
    runs = OrderedDict()
    for b in json.load(open(path))["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
            continue
        # Drop Google Benchmark's suffixes (min_time:, iterations:, repeats:, manual_time, ...).
        parts = [p for p in b["run_name"].split("/")
                 if ":" not in p and p not in ("manual_time", "real_time", "process_time")]
        if len(parts) < 3:
            continue
        scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
        r = ("/".join(parts[:-2]), parts[-2], parts[-1], b["real_time"] * scale,
             b.get("GFLOPs", 0.0), b.get("GBs", 0.0))
        key = (r[0], r[1], r[2])
        if key not in runs or r[3] < runs[key][3]:
            runs[key] = r
    return runs

ceil = best_runs(sys.argv[1])
runs = best_runs(sys.argv[2])
peak = ceil.get(("ceiling", "fma_peak", "host"), (0,) * 6)[4]
triad = ceil.get(("ceiling", "stream_triad", "host"), (0,) * 6)[5]
peers = ("openblas", "eigen")

def rate(r):
    return (r[4], "GFLOP/s", peak) if r[4] > 0 else (r[5], "GB/s", triad)

rows = [("op", "shape", "impl", "ms", "rate", "unit", "peer", "peer rate", "ratio", "% ceiling")]
for (op, shape, impl), r in runs.items():
    if impl in peers or op == "ceiling":
        continue
    value, unit, ceiling = rate(r)
    peer = next((runs[(op, shape, p)] for p in peers if (op, shape, p) in runs), None)
    peer_value = rate(peer)[0] if peer else 0.0
    timed_only = value == 0  # no rate counter: compare times
    rows.append((op, shape, impl, "%.3f" % r[3], "-" if timed_only else "%.1f" % value,
                 "ms" if timed_only else unit,
                 "%s %.3f ms" % (peer[2], peer[3]) if peer else "-",
                 "%.1f" % peer_value if peer and peer_value else "-",
                 "%.2f" % (peer[3] / r[3]) if peer and r[3] > 0 else "-",
                 "%.0f%%" % (100 * value / ceiling) if ceiling and value else "-"))
widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
print("ceilings: FMA peak %.1f GFLOP/s, STREAM triad %.1f GB/s (2 threads); OPENBLAS_NUM_THREADS=%s"
      % (peak, triad, sys.argv[3]))
for i, row in enumerate(rows):
    print("  ".join(c.ljust(w) if j < 3 else c.rjust(w) for j, (c, w) in enumerate(zip(row, widths))))
    if i == 0:
        print("  ".join("-" * w for w in widths))
PY
if [[ ${#filter[@]} -gt 0 ]]; then
  echo
  scripts/bench_e2e.sh "$build" "$@"  # bench_env.sh moved to the checkout
fi
