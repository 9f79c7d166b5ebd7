#!/usr/bin/env bash
# Runs the benchmarks (benchmarks/, binary coamd_bench) and prints one table: each coamd result
# beside its peer (OpenBLAS) and the machine's ceilings measured in the same run (FMA peak for
# GFLOP/s, STREAM triad for GB/s). ratio = peer time / coamd time (> 1: coamd is faster). With
# repetitions, each row shows the best one. Without a --benchmark_filter, and with PyTorch
# installed, the end-to-end stages are timed against it by bench_e2e.sh and its table follows, so
# that one command prints every comparison.
#   scripts/bench.sh [build-dir] [coamd_bench flags, e.g. --benchmark_filter=gemm --benchmark_repetitions=3]
# The coamd rows run in the caller's environment. The OpenBLAS rows run in a second coamd_bench
# at the peer's best: an environment may force an old core type (OPENBLAS_CORETYPE, with
# OPENBLAS_L2_SIZE) that OpenBLAS needed when it misdetected a newer CPU, so each candidate core
# type is first probed on the selected OpenBLAS rows (short runs, every core): a crash or a
# result that differs from coamd's on the benchmark's inputs (bench_util.h) excludes it, and the
# fastest (geometric mean) is kept. The rows are then timed with as many threads as cores and
# with one, each row keeping the faster. The table's header says what was found.
set -euo pipefail
source "$(dirname "$0")/bench_env.sh"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
json="$build/bench.json"
# The ceilings are always measured, whatever the filter selects.
"$bench" --benchmark_filter='^ceiling/' --benchmark_out="$build/bench-ceiling.json" \
  --benchmark_out_format=json >/dev/null
filter=()
if [[ " $* " != *" --benchmark_filter="* ]] && /usr/bin/python3 -c 'import torch' 2>/dev/null; then
  filter=(--benchmark_filter='-^e2e_')  # timed beside the peer below instead
fi

# The selected benchmarks, split into coamd's and the peer's, each as a regex of exact names.
names_regex() {
  /usr/bin/python3 -c '
import re, sys
names = sorted({"/".join(l.split("/")[:3]) for l in sys.stdin if l.count("/") >= 2
                and not l.startswith("ceiling/") and (l.split("/")[2] == "openblas") == (sys.argv[1] == "peer")})
print("^(" + "|".join(re.sub(r"([.+*?()\[\]{}|^$\\])", r"\\\1", n) for n in names) + ")(/|$)" if names else "")
' "$1"
}
listed=$("$bench" "${filter[@]}" "$@" --benchmark_list_tests)
coamd_rows=$(names_regex coamd <<<"$listed")
peer_rows=$(names_regex peer <<<"$listed")

# Prints "<version and build>|<core type OpenBLAS runs>" of the library coamd_bench loads.
openblas_query=(/usr/bin/python3 -c '
import ctypes, sys
lib = ctypes.CDLL(sys.argv[1])
lib.openblas_get_config.restype = lib.openblas_get_corename.restype = ctypes.c_char_p
print(lib.openblas_get_config().decode().strip() + "|" + lib.openblas_get_corename().decode())
' "$(ldd "$bench" | awk '/libopenblas/ {print $3; exit}')")

peer_jsons=()
search="$build/bench-peer-search.tsv"  # candidate, core type run, status, geomean ms
: >"$search"
if [[ -n $peer_rows ]]; then
  tried=" " best="" best_ms=""
  for core in caller auto Haswell SkylakeX Cooperlake SapphireRapids Zen; do
    [[ $core == caller && -z ${OPENBLAS_CORETYPE:-}${OPENBLAS_L2_SIZE:-} ]] && continue
    effective=$(in_peer_env "$core" "$cores" "${openblas_query[@]}" 2>/dev/null | cut -d'|' -f2 || true)
    label="$core" key="$effective/"  # the same kernels with the same L2 size are tried once
    if [[ $core == caller ]]; then
      label="caller (OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-} OPENBLAS_L2_SIZE=${OPENBLAS_L2_SIZE:-})"
      key+="${OPENBLAS_L2_SIZE:-}"
    fi
    if [[ -z $effective || $tried == *" $key "* ]]; then
      printf '%s\t%s\t%s\t\n' "$label" "${effective:-?}" \
        "$([[ -n $effective ]] && echo "skipped: the same as one tried" || echo "excluded: OpenBLAS did not load")" >>"$search"
      continue
    fi
    tried+="$key "
    probe="$build/bench-peer-probe.json"
    rm -f "$probe"
    rc=0
    in_peer_env "$core" "$cores" env COAMD_BENCH_MIN_TIME=0.05 timeout 900 "$bench" \
      --benchmark_filter="$peer_rows" --benchmark_out="$probe" --benchmark_out_format=json \
      >/dev/null 2>"$build/bench-peer-probe.log" || rc=$?
    status=$(/usr/bin/python3 - "$probe" "$rc" <<'PY'
import json, math, sys
path, rc = sys.argv[1], int(sys.argv[2])
if rc != 0:
    print("excluded: coamd_bench exited with %d%s" % (rc, " (signal %d)" % (rc - 128) if rc > 128 else ""))
    sys.exit()
runs = [b for b in json.load(open(path))["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
bad = [b for b in runs if b.get("error_occurred")]
if bad:
    print("excluded: %s: %s" % (bad[0]["run_name"].split("/min_time")[0], bad[0].get("error_message", "")))
else:
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}
    ms = [b["real_time"] * scale[b["time_unit"]] for b in runs]
    print("ok\t%.4f" % math.exp(sum(map(math.log, ms)) / len(ms)))
PY
)
    printf '%s\t%s\t%s\n' "$label" "$effective" "$status" >>"$search"
    if [[ $status == ok* ]]; then
      ms=${status#ok$'\t'}
      if [[ -z $best ]] || /usr/bin/python3 -c "import sys; sys.exit(not $ms < $best_ms)"; then
        best=$core best_ms=$ms
      fi
    fi
  done
  if [[ -n $best ]]; then
    threads=("$cores")
    [[ $cores -gt 1 ]] && threads+=(1)
    for t in "${threads[@]}"; do
      in_peer_env "$best" "$t" "$bench" "$@" --benchmark_filter="$peer_rows" \
        --benchmark_out="$build/bench-peer-${t}t.json" --benchmark_out_format=json >&2
      peer_jsons+=("$build/bench-peer-${t}t.json")
    done
    printf 'best\t%s\t%s\n' "$best" "$(in_peer_env "$best" "$cores" "${openblas_query[@]}")" >>"$search"
  else
    echo "bench.sh: no OpenBLAS core type ran correctly; the table has no peer rows" >&2
  fi
fi
if [[ -n $coamd_rows ]]; then
  "$bench" "$@" --benchmark_filter="$coamd_rows" --benchmark_out="$json" \
    --benchmark_out_format=json >&2
else
  echo '{"benchmarks": []}' >"$json"
fi
/usr/bin/python3 - "$build/bench-ceiling.json" "$json" "$search" "${peer_jsons[@]}" <<'PY'
import json, sys
from collections import OrderedDict

def best_runs(paths, runs=None):
    """name -> (op, shape, impl, ms, gflops, gbs, label), keeping the fastest repetition."""
    runs = OrderedDict() if runs is None else runs
    for path in paths:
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
                 b.get("GFLOPs", 0.0), b.get("GBs", 0.0), b.get("label", ""))
            key = (r[0], r[1], r[2])
            if key not in runs or r[3] < runs[key][3]:
                runs[key] = r
    return runs

ceil = best_runs([sys.argv[1]])
runs = best_runs([sys.argv[2]])
peer_runs = best_runs(sys.argv[4:])
peak_run = ceil.get(("ceiling", "fma_peak", "host"), (0,) * 7)
peak = peak_run[4]
triad = ceil.get(("ceiling", "stream_triad", "host"), (0,) * 7)[5]
peers = ("openblas", "eigen")

def rate(r):
    return (r[4], "GFLOP/s", peak) if r[4] > 0 else (r[5], "GB/s", triad)

def of_ceiling(r):
    value, _, ceiling = rate(r)
    return "%.0f%%" % (100 * value / ceiling) if ceiling and value else "-"

rows = [("op", "shape", "impl", "ms", "rate", "unit", "% ceil", "peer", "peer rate", "peer % ceil",
         "ratio")]
for (op, shape, impl), r in runs.items():
    if impl in peers or op == "ceiling":
        continue
    value, unit, ceiling = rate(r)
    peer = next((src[(op, shape, p)] for src in (peer_runs, runs) for p in peers
                 if (op, shape, p) in src), None)
    peer_value = rate(peer)[0] if peer else 0.0
    threads = peer[6].split()[-1] if peer and peer[6] else ""
    timed_only = value == 0  # no rate counter: compare times
    rows.append((op, shape, impl, "%.3f" % r[3], "-" if timed_only else "%.1f" % value,
                 "ms" if timed_only else unit, of_ceiling(r),
                 "%s %s %.3f ms" % (peer[2], threads, peer[3]) if peer else "-",
                 "%.1f" % peer_value if peer and peer_value else "-",
                 of_ceiling(peer) if peer else "-",
                 "%.2f" % (peer[3] / r[3]) if peer and r[3] > 0 else "-"))
widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
print("ceilings (this run): FMA peak %.1f GFLOP/s (%s), STREAM triad %.1f GB/s (2 threads)"
      % (peak, peak_run[6] or "?", triad))
search = [line.rstrip("\n").split("\t") for line in open(sys.argv[3]) if line.strip()]
best = next((s for s in search if s[0] == "best"), None)
if best:
    config, core = best[2].split("|")
    setting = {"caller": "the caller's OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE",
               "auto": "OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset"}.get(
                   best[1], "OPENBLAS_CORETYPE=%s, OPENBLAS_L2_SIZE unset" % best[1])
    print("peer: %s; core type %s (%s); OPENBLAS_NUM_THREADS per row the faster of %s"
          % (config, core, setting, ", ".join(p.rsplit("-", 1)[1][:-len(".json")] for p in sys.argv[4:])))
for s in search:
    if s[0] != "best":
        print("  core type %s -> %s: %s" % (s[0], s[1], " ".join(s[2:]).replace("ok ", "ok, geomean ")
                                              + (" ms" if s[2] == "ok" else "")))
for i, row in enumerate(rows):
    print("  ".join(c.ljust(w) if j < 3 else c.rjust(w) for j, (c, w) in enumerate(zip(row, widths))))
    if i == 0:
        print("  ".join("-" * w for w in widths))
PY
if [[ ${#filter[@]} -gt 0 ]]; then
  echo
  # bench_env.sh moved to the checkout; PyTorch's BLAS is this OpenBLAS, at the core type found
  PEER_OPENBLAS_CORETYPE="${best:-auto}" scripts/bench_e2e.sh "$build" "$@"
fi
