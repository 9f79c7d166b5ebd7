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
# with one, each row keeping the faster, in ROUNDS (default 1) rounds alternating with coamd's.
# Each invocation measures the ceilings beside its rows. The table's header says what was found.
set -euo pipefail
source "$(dirname "$0")/bench_env.sh"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
rounds="${ROUNDS:-1}"
probe_s=0.05  # seconds per row of a probe pass
filter=()
if [[ " $* " != *" --benchmark_filter="* ]] && /usr/bin/python3 -c 'import torch' 2>/dev/null; then
  filter=(--benchmark_filter='-^e2e_')  # timed beside the peer below instead
fi

# The selected benchmarks, split into coamd's and the peer's, each as "name|name|..." of exact
# names for a --benchmark_filter.
names() {
  /usr/bin/python3 -c '
import re, sys
names = sorted({"/".join(l.split("/")[:3]) for l in sys.stdin if l.count("/") >= 2
                and not l.startswith("ceiling/") and (l.split("/")[2] == "openblas") == (sys.argv[1] == "peer")})
print("|".join(re.sub(r"([.+*?()\[\]{}|^$\\])", r"\\\1", n) for n in names))
' "$1"
}
listed=$("$bench" "${filter[@]}" "$@" --benchmark_list_tests)
coamd_rows=$(names coamd <<<"$listed")
peer_rows=$(names peer <<<"$listed")
# Every timed invocation also measures the ceilings; the table takes the run's best of each.
with_ceilings() { echo "^(ceiling/fma_peak/host|ceiling/stream_triad/host|$1)(/|$)"; }

# "<version and build>|<core type it runs>" of the OpenBLAS coamd_bench loads.
openblas_query=(/usr/bin/python3 benchmarks/peer/openblas_info.py
  "$(ldd "$bench" | awk '/libopenblas/ {print $3; exit}')")

rm -f "$build"/bench-coamd-*.json "$build"/bench-peer-*.json
search="$build/bench-peer-search.tsv"  # candidate, core type run, status[, geomean ms]
: >"$search"
best=""
threads=("$cores")
((cores > 1)) && threads+=(1)
if [[ -n $peer_rows ]]; then
  # The candidates that load, one per distinct core type (and L2 size) OpenBLAS runs with them.
  tried=" " candidates=()
  for core in caller auto Haswell SkylakeX Cooperlake SapphireRapids Zen; do
    [[ $core == caller && -z ${OPENBLAS_CORETYPE:-}${OPENBLAS_L2_SIZE:-} ]] && continue
    effective=$(in_peer_env "$core" "$cores" "${openblas_query[@]}" 2>/dev/null | cut -d'|' -f2 || true)
    key="$effective/"
    [[ $core == caller ]] && key+="${OPENBLAS_L2_SIZE:-}"
    if [[ -z $effective ]]; then
      printf '%s\t?\texcluded: OpenBLAS did not load\n' "$core" >>"$search"
    elif [[ $tried == *" $key "* ]]; then
      printf '%s\t%s\tskipped: the same as one tried\n' "$core" "$effective" >>"$search"
    else
      tried+="$key " candidates+=("$core/$effective")
    fi
  done
  # Two short passes over the candidates (a busy spell of a shared machine then hits one pass of
  # a candidate, not all of it); each keeps per row its faster pass.
  for pass in 1 2; do
    for candidate in "${candidates[@]}"; do
      core=${candidate%%/*} probe="$build/bench-peer-probe-${candidate%%/*}-$pass.json"
      [[ -e $build/bench-peer-probe-$core.failed ]] && continue
      in_peer_env "$core" "$cores" env COAMD_BENCH_MIN_TIME="$probe_s" timeout 900 "$bench" \
        --benchmark_filter="^($peer_rows)(/|\$)" --benchmark_out="$probe" \
        --benchmark_out_format=json >/dev/null 2>"$build/bench-peer-probe.log" ||
        echo $? >"$build/bench-peer-probe-$core.failed"
    done
  done
  best=$(/usr/bin/python3 - "$build" "$search" "${candidates[@]}" <<'PY'
import glob, json, math, os, sys
build, search, candidates = sys.argv[1], sys.argv[2], sys.argv[3:]
scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}
best, best_ms = "", math.inf
with open(search, "a") as out:
    for candidate in candidates:
        core, effective = candidate.split("/", 1)
        failed = "%s/bench-peer-probe-%s.failed" % (build, core)
        if os.path.exists(failed):
            rc = int(open(failed).read())
            out.write("%s\t%s\texcluded: coamd_bench exited with %d%s\n" % (
                core, effective, rc, " (signal %d)" % (rc - 128) if rc > 128 else ""))
            continue
        rows, error = {}, None
        for path in glob.glob("%s/bench-peer-probe-%s-*.json" % (build, core)):
            for b in json.load(open(path))["benchmarks"]:
                if b.get("run_type", "iteration") != "iteration":
                    continue
                name = b["run_name"].split("/min_time")[0]
                if b.get("error_occurred"):
                    error = error or "%s: %s" % (name, b.get("error_message", ""))
                ms = b["real_time"] * scale[b["time_unit"]]
                rows[name] = min(rows.get(name, math.inf), ms)
        if error:
            out.write("%s\t%s\texcluded: %s\n" % (core, effective, error))
            continue
        geomean = math.exp(sum(map(math.log, rows.values())) / len(rows))
        out.write("%s\t%s\tok\t%.4f\n" % (core, effective, geomean))
        if geomean < best_ms:
            best, best_ms = core, geomean
print(best)
PY
)
  rm -f "$build"/bench-peer-probe-*
  if [[ -n $best ]]; then
    printf 'best\t%s\t%s\n' "$best" "$(in_peer_env "$best" "$cores" "${openblas_query[@]}")" >>"$search"
  else
    echo "bench.sh: no OpenBLAS core type ran correctly; the table has no peer rows" >&2
  fi
fi
# ROUNDS alternating rounds of the peer (at each thread count) and coamd; each row keeps its
# fastest run over rounds and repetitions.
for ((r = 1; r <= rounds; ++r)); do
  if [[ -n $best ]]; then
    for t in "${threads[@]}"; do
      in_peer_env "$best" "$t" "$bench" "$@" --benchmark_filter="$(with_ceilings "$peer_rows")" \
        --benchmark_out="$build/bench-peer-${t}t-$r.json" --benchmark_out_format=json >&2
    done
  fi
  "$bench" "$@" --benchmark_filter="$(with_ceilings "$coamd_rows")" \
    --benchmark_out="$build/bench-coamd-$r.json" --benchmark_out_format=json >&2
done
/usr/bin/python3 - "$build" "$search" "${OPENBLAS_CORETYPE:-}" "${OPENBLAS_L2_SIZE:-}" "$probe_s" <<'PY'
import glob, json, sys
from collections import OrderedDict

build, search_path, caller_core, caller_l2, probe_s = sys.argv[1:6]

def ceilings(path):
    """(FMA GFLOP/s, its ISA, STREAM triad GB/s) measured in the invocation that wrote path."""
    fma, isa, triad = 0.0, "?", 0.0
    for b in json.load(open(path))["benchmarks"]:
        if b["run_name"].startswith("ceiling/fma_peak/") and b.get("GFLOPs", 0) > fma:
            fma, isa = b["GFLOPs"], b.get("label", "?")
        if b["run_name"].startswith("ceiling/stream_triad/"):
            triad = max(triad, b.get("GBs", 0.0))
    return fma, isa, triad

def best_runs(paths):
    """(op, shape, impl) -> (op, shape, impl, ms, gflops, gbs, label, path), the fastest run."""
    runs = OrderedDict()
    for path in paths:
        for b in json.load(open(path))["benchmarks"]:
            if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
                continue
            # Drop Google Benchmark's suffixes (min_time:, iterations:, repeats:, manual_time, ...).
            parts = [p for p in b["run_name"].split("/")
                     if ":" not in p and p not in ("manual_time", "real_time", "process_time")]
            if len(parts) < 3 or parts[0] == "ceiling":
                continue
            scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
            r = ("/".join(parts[:-2]), parts[-2], parts[-1], b["real_time"] * scale,
                 b.get("GFLOPs", 0.0), b.get("GBs", 0.0), b.get("label", ""), path)
            key = r[:3]
            if key not in runs or r[3] < runs[key][3]:
                runs[key] = r
    return runs

coamd_files = sorted(glob.glob(build + "/bench-coamd-*.json"))
peer_files = sorted(glob.glob(build + "/bench-peer-*t-*.json"))
ceiling = {path: ceilings(path) for path in coamd_files + peer_files}
runs, peer_runs = best_runs(coamd_files), best_runs(peer_files)
peers = ("openblas", "eigen")

# The machine's ceilings: the best of this run's measurements (one per invocation; on a shared
# machine each is as slowed as the rows beside it, the best is the least slowed).
fma = max([c[0] for c in ceiling.values()] or [0.0])
triad = max([c[2] for c in ceiling.values()] or [0.0])

def rate(r):
    return (r[4], "GFLOP/s", fma) if r[4] > 0 else (r[5], "GB/s", triad)

def of_ceiling(r):
    value, _, limit = rate(r)
    return "%.0f%%" % (100 * value / limit) if limit and value else "-"

rows = [("op", "shape", "impl", "ms", "rate", "unit", "% ceil", "peer", "peer rate", "peer % ceil",
         "ratio")]
for (op, shape, impl), r in runs.items():
    if impl in peers:
        continue
    value, unit, _ = rate(r)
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

def span(files, i, fmt):
    values = sorted(ceiling[f][i] for f in files)
    return (fmt % values[0] + ("-" + fmt % values[-1] if values[-1] != values[0] else "")) if values else "-"

print("ceilings: FMA peak %.0f GFLOP/s (%s), STREAM triad %.1f GB/s (2 threads), the best of this "
      "run's %d measurements (one per invocation; FMA %s beside coamd's rows, %s beside the "
      "peer's); %d round(s)" % (fma, ceiling[coamd_files[0]][1] if coamd_files else "?", triad,
                                len(ceiling), span(coamd_files, 0, "%.0f"), span(peer_files, 0, "%.0f"),
                                len(coamd_files)))
order = ["caller", "auto", "Haswell", "SkylakeX", "Cooperlake", "SapphireRapids", "Zen", "best"]
search = sorted((line.rstrip("\n").split("\t") for line in open(search_path) if line.strip()),
                key=lambda s: order.index(s[0]) if s[0] in order else len(order))
caller = "caller's (OPENBLAS_CORETYPE=%s, OPENBLAS_L2_SIZE=%s)" % (caller_core or "unset",
                                                                   caller_l2 or "unset")
named = lambda core: {"caller": caller, "auto": "unset (detected)"}.get(core, core)
best = next((s for s in search if s[0] == "best"), None)
if best:
    config, core = best[2].split("|")
    setting = {"caller": "the " + caller, "auto": "OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset"}.get(
        best[1], "OPENBLAS_CORETYPE=%s, OPENBLAS_L2_SIZE unset" % best[1])
    threads = sorted({f.rsplit("/bench-peer-", 1)[1].split("-")[0] for f in peer_files}, reverse=True)
    print("peer: %s; core type %s (%s); OPENBLAS_NUM_THREADS per row the faster of %s; coamd rows "
          "in the %s environment" % (config, core, setting, ", ".join(threads), caller))
print("core types probed (all cores, 2 passes of %s s per row, result checked against coamd's):"
      % probe_s)
for s in search:
    if s[0] != "best":
        status = "ok, geomean %s ms" % s[3] if s[2] == "ok" else s[2]
        print("  %s -> %s: %s" % (named(s[0]), s[1], status))
widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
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
