#!/usr/bin/env bash
# End-to-end comparison with the PyTorch peer (issue 5): runs benchmarks/peer/pytorch_peer.py with
# its default threading and with OPENBLAS_NUM_THREADS=1, then coamd_bench's e2e_* benchmarks, and
# prints one table: stage, preset, coamd ms, PyTorch ms (default), PyTorch ms (1 BLAS thread),
# speed-up of coamd over the faster peer (peer ms / coamd ms; > 1 means coamd is faster), and
# OpenCL launches per coamd step. Each side runs ROUNDS times (default 3), alternating peer and
# coamd, so that a slow spell of a shared machine does not fall on one side only; the table shows
# the median over rounds of each side's per-round time (peer: its median step; coamd: the mean of
# its iterations) and the range of the per-round speed-ups.
#   [ROUNDS=n] scripts/bench_e2e.sh [build-dir] [coamd_bench flags]
set -euo pipefail
source "$(dirname "$0")/bench_env.sh"
peer=benchmarks/peer/pytorch_peer.py
rounds="${ROUNDS:-3}"
for ((r = 1; r <= rounds; ++r)); do
  (unset OPENBLAS_NUM_THREADS; /usr/bin/python3 "$peer") >"$build/peer-default-$r.jsonl"
  OPENBLAS_NUM_THREADS=1 /usr/bin/python3 "$peer" >"$build/peer-1thread-$r.jsonl"
  "$bench" --benchmark_filter='^e2e_' --benchmark_out="$build/bench-e2e-$r.json" \
    --benchmark_out_format=json "$@" >&2
done
/usr/bin/python3 - "$build" "$rounds" <<'PY'
import json, statistics, sys

# coamd's e2e_<stage> benchmarks pair with the peer's "stage"; names that differ are mapped here.
stages = {"e2e_transformer_block": "transformer_block_fwd_bwd"}
build, rounds = sys.argv[1], int(sys.argv[2])

def peer(path):
    return {(r["stage"], r["preset"]): r["median_ms"] for r in map(json.loads, open(path)) if r}

def coamd(path):
    out = {}
    for b in json.load(open(path))["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
            continue
        op, preset = b["run_name"].split("/")[:2]
        scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
        out[(stages.get(op, op[len("e2e_"):]), preset)] = (b["real_time"] * scale,
                                                            b.get("launches", 0), b.get("label", ""))
    return out

runs = [(coamd("%s/bench-e2e-%d.json" % (build, r)), peer("%s/peer-default-%d.jsonl" % (build, r)),
         peer("%s/peer-1thread-%d.jsonl" % (build, r))) for r in range(1, rounds + 1)]
median = lambda values: statistics.median(values) if values else None
fmt = lambda v: "-" if v is None else "%.2f" % v
rows = [("stage", "preset", "coamd ms", "torch ms", "torch 1t ms", "speed-up", "per round", "launches")]
labels = []
for key in runs[0][0]:
    ours = [c[key][0] for c, _, _ in runs if key in c]
    default = [d[key] for _, d, _ in runs if key in d]
    single = [s[key] for _, _, s in runs if key in s]
    per_round = [min(v for v in (d.get(key), s.get(key)) if v is not None) / c[key][0]
                 for c, d, s in runs if key in c and (key in d or key in s)]
    peers = [v for v in (median(default), median(single)) if v is not None]
    t = median(ours)
    rows.append((key[0], key[1], fmt(t), fmt(median(default)), fmt(median(single)),
                 "%.2fx" % (min(peers) / t) if peers else "-",
                 "%.2f-%.2fx" % (min(per_round), max(per_round)) if per_round else "-",
                 "%.0f" % runs[0][0][key][1]))
    if runs[0][0][key][2]:
        labels.append("%s/%s: %s" % (key[0], key[1], runs[0][0][key][2]))
first = json.loads(open("%s/peer-default-1.jsonl" % build).readline() or "{}")
print("peer: %s, torch threads %s; %d alternating rounds; speed-up = faster peer ms / coamd ms, "
      "from the medians over rounds" % (first.get("peer", "?"), first.get("torch_threads", "?"), rounds))
widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
for i, r in enumerate(rows):
    print("  ".join(c.ljust(w) if j < 2 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths))))
    if i == 0:
        print("  ".join("-" * w for w in widths))
for line in labels:
    print("top kernels " + line)
PY
