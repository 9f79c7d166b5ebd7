#!/usr/bin/env bash
# End-to-end comparison with the PyTorch peer (issue 5): runs benchmarks/peer/pytorch_peer.py with
# its default threading and with OPENBLAS_NUM_THREADS=1, then coamd_bench's e2e_* benchmarks, and
# prints one table: stage, preset, coamd ms, PyTorch ms (default), PyTorch ms (1 BLAS thread),
# speed-up of coamd over the faster peer (peer ms / coamd ms; > 1 means coamd is faster), and
# OpenCL launches per coamd step. Times are medians per step (coamd: the mean of its iterations).
#   scripts/bench_e2e.sh [build-dir] [coamd_bench flags]
set -euo pipefail
source "$(dirname "$0")/bench_env.sh"
peer=benchmarks/peer/pytorch_peer.py
(unset OPENBLAS_NUM_THREADS; /usr/bin/python3 "$peer") >"$build/peer-default.jsonl"
OPENBLAS_NUM_THREADS=1 /usr/bin/python3 "$peer" >"$build/peer-1thread.jsonl"
json="$build/bench-e2e.json"
"$bench" --benchmark_filter='^e2e_' --benchmark_out="$json" --benchmark_out_format=json "$@" >&2
/usr/bin/python3 - "$json" "$build/peer-default.jsonl" "$build/peer-1thread.jsonl" <<'PY'
import json, sys

# coamd's e2e_<stage> benchmarks pair with the peer's "stage"; names that differ are mapped here.
stages = {"e2e_transformer_block": "transformer_block_fwd_bwd"}

def peer(path):
    return {(r["stage"], r["preset"]): r for r in map(json.loads, open(path)) if r}

coamd = {}
for b in json.load(open(sys.argv[1]))["benchmarks"]:
    if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
        continue
    op, preset = b["run_name"].split("/")[:2]
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
    coamd[(stages.get(op, op[len("e2e_"):]), preset)] = (b["real_time"] * scale, b.get("launches", 0), b.get("label", ""))
default, single = peer(sys.argv[2]), peer(sys.argv[3])

def ms(table, key):
    return table[key]["median_ms"] if key in table else None

fmt = lambda v: "-" if v is None else "%.2f" % v
rows = [("stage", "preset", "coamd ms", "torch ms", "torch 1t ms", "speed-up", "launches")]
labels = []
for key, (t, launches, label) in coamd.items():
    peers = [v for v in (ms(default, key), ms(single, key)) if v is not None]
    rows.append((key[0], key[1], fmt(t), fmt(ms(default, key)), fmt(ms(single, key)),
                 "%.2fx" % (min(peers) / t) if peers else "-", "%.0f" % launches))
    if label:
        labels.append("%s/%s: %s" % (key[0], key[1], label))
any_peer = next(iter(default.values()), {})
print("peer: %s, torch threads %s; speed-up = faster peer ms / coamd ms"
      % (any_peer.get("peer", "?"), any_peer.get("torch_threads", "?")))
widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
for i, r in enumerate(rows):
    print("  ".join(c.ljust(w) if j < 2 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths))))
    if i == 0:
        print("  ".join("-" * w for w in widths))
for line in labels:
    print("top kernels " + line)
PY
