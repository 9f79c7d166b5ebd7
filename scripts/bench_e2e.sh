#!/usr/bin/env bash
# End-to-end comparison with the PyTorch peer (issue 5): runs benchmarks/peer/pytorch_peer.py with
# as many intra-op threads (torch.set_num_threads) and OpenBLAS threads as cores (OpenMP threads
# waiting passively, and spinning as by default), and with one of each, then coamd_bench's e2e_*
# benchmarks, and prints one table: stage, preset, coamd ms, PyTorch ms in each setting,
# speed-up of coamd over the fastest peer setting (peer ms / coamd ms;
# > 1 means coamd is faster), and OpenCL launches per coamd step. PyTorch's BLAS is OpenBLAS: the
# peer runs with its core type detected (PEER_OPENBLAS_CORETYPE=auto, the default; bench.sh passes
# the one its GEMM probe found fastest; "caller" keeps the caller's OPENBLAS_CORETYPE and
# OPENBLAS_L2_SIZE). coamd runs in the caller's environment. Each side runs ROUNDS times (default
# 3), alternating peer and coamd, so that a slow spell of a shared machine does not fall on one
# side only; the table shows the median over rounds of each side's per-round time (peer: its
# median step; coamd: the mean of its iterations) and the range of the per-round speed-ups.
# PEER_ARGS passes pytorch_peer.py flags (e.g. "--only ae --presets tiny,small", with a matching
# --benchmark_filter for coamd). PEER_CONFIGS replaces the peer settings tried (e.g. "2t-passive 1t").
# Generation (issue 11: peer stage "generate" / "generate_guided", preset "<preset>_b<batch>") gets a
# second table per generated motion, with coamd's OpenCL launches per masked-generation step, the
# GEMMs' rate on both sides against the FMA ceiling, and the largest speed-up that coamd's launches
# and GEMM work leave within reach on this machine (the comment above that table):
#   ROUNDS=1 PEER_ARGS="--only generate --presets tiny,small" scripts/bench_e2e.sh build --benchmark_filter='^e2e_generate'
# The recognizer (issue 9: peer stages "mar" = mar_train_step/<preset> and "mar_guidance" =
# mar_guidance/b<batch>, the paper preset, as coamd_bench's) has the same stage names on both sides:
#   ROUNDS=1 PEER_ARGS="--only mar --presets tiny,small --quick" scripts/bench_e2e.sh build --benchmark_filter='^e2e_mar_train_step/(tiny|small)/'
#   ROUNDS=1 PEER_ARGS="--only mar_guidance --presets paper --quick" scripts/bench_e2e.sh build --benchmark_filter='^e2e_mar_guidance/'
# Where both sides report a network's parameter count they are printed, and a difference fails the script.
#   [ROUNDS=n] [PEER_CONFIGS=...] [PEER_OPENBLAS_CORETYPE=auto|caller|<core type>] [PEER_ARGS=...] scripts/bench_e2e.sh [build-dir] [coamd_bench flags]
set -euo pipefail
source "$(dirname "$0")/bench_env.sh"
peer=benchmarks/peer/pytorch_peer.py
rounds="${ROUNDS:-3}"
core="${PEER_OPENBLAS_CORETYPE:-auto}"
# Peer settings tried: <threads>t[-passive]. With more than one thread, OpenMP's waiting threads
# spin by default, which on a busy machine made a transformer block 10x slower (tiny: 850 ms
# against 67 ms single-threaded, load 6.6 on 2 cores); OMP_WAIT_POLICY=PASSIVE puts them to sleep.
configs=(1t)
((cores > 1)) && configs=("${cores}t-passive" "${cores}t" 1t)
[[ -n ${PEER_CONFIGS:-} ]] && read -ra configs <<<"$PEER_CONFIGS"
# The machine's FMA ceiling before and after each round, for the generation table's rates: on a
# shared host it can change under a run (seen here: 458 GFLOP/s, then 229 once both vCPUs shared
# one core), and the table then says so.
ceiling() {
  "$bench" --benchmark_filter='^ceiling/fma_peak/' --benchmark_out="$build/bench-ceiling-$1.json" \
    --benchmark_out_format=json >/dev/null
}
for ((r = 1; r <= rounds; ++r)); do
  ceiling "$r-before"
  for config in "${configs[@]}"; do
    t=${config%%t*} wait=()
    [[ $config == *-passive ]] && wait=(OMP_WAIT_POLICY=PASSIVE)
    in_peer_env "$core" "$t" "${wait[@]}" /usr/bin/python3 "$peer" --torch-threads "$t" \
      ${PEER_ARGS:-} >"$build/peer-$config-$r.jsonl"
  done
  "$bench" --benchmark_filter='^e2e_' --benchmark_out="$build/bench-e2e-$r.json" \
    --benchmark_out_format=json "$@" >&2
  ceiling "$r-after"
done
/usr/bin/python3 - "$build" "$rounds" "$core" "${configs[@]}" <<'PY'
import json, os, statistics, sys

# coamd's e2e_<stage> benchmarks pair with the peer's "stage"; names that differ are mapped here.
stages = {"e2e_transformer_block": "transformer_block_fwd_bwd"}
build, rounds, core, configs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:]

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
                                                            b.get("launches", 0), b.get("label", ""),
                                                            b.get("params"))
    return out

# Per round: coamd's times and the peer's in each setting.
runs = [(coamd("%s/bench-e2e-%d.json" % (build, r)),
         [peer("%s/peer-%s-%d.jsonl" % (build, c, r)) for c in configs]) for r in range(1, rounds + 1)]
median = lambda values: statistics.median(values) if values else None
fmt = lambda v: "-" if v is None else "%.2f" % v
rows = [("stage", "preset", "coamd ms") + tuple("torch %s ms" % c for c in configs) +
        ("speed-up", "per round", "launches")]
labels = []
launch_key = ("launch", "axpy_1")  # no peer: it prices a launch for the generation table
for key in runs[0][0]:
    if key == launch_key:
        continue
    ours = [c[key][0] for c, _ in runs if key in c]
    medians = [median([p[i][key] for _, p in runs if key in p[i]]) for i in range(len(configs))]
    per_round = [min(q[key] for q in p if key in q) / c[key][0]
                 for c, p in runs if key in c and any(key in q for q in p)]
    peers = [v for v in medians if v is not None]
    t = median(ours)
    rows.append((key[0], key[1], fmt(t)) + tuple(fmt(m) for m in medians) +
                ("%.2fx" % (min(peers) / t) if peers else "-",
                 "%.2f-%.2fx" % (min(per_round), max(per_round)) if per_round else "-",
                 "%.0f" % runs[0][0][key][1]))
    if runs[0][0][key][2]:
        labels.append("%s/%s: %s" % (key[0], key[1], runs[0][0][key][2]))
first = json.loads(open("%s/peer-%s-1.jsonl" % (build, configs[0])).readline() or "{}")
setting = {"auto": "OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE unset",
           "caller": "the caller's OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE"}.get(
               core, "OPENBLAS_CORETYPE=%s, OPENBLAS_L2_SIZE unset" % core)
print("peer: %s (default intra-op threads %s), BLAS %s (%s); torch Nt = torch.set_num_threads(N) "
      "and OPENBLAS_NUM_THREADS=N, passive: OMP_WAIT_POLICY=PASSIVE; %d alternating rounds; speed-up = faster peer ms / coamd ms, "
      "from the medians over rounds" % (first.get("peer", "?"), first.get("default_threads", "?"),
                                        first.get("blas", "?"), setting, rounds))
widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
for i, r in enumerate(rows):
    print("  ".join(c.ljust(w) if j < 2 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths))))
    if i == 0:
        print("  ".join("-" * w for w in widths))
for line in labels:
    print("top kernels " + line)

# The peer does coamd's work only with coamd's network: where both report a parameter count
# (coamd's "params" counter, the peer's "params"), they must agree.
peer_params = {(r["stage"], r["preset"]): r["params"]
               for r in map(json.loads, open("%s/peer-%s-1.jsonl" % (build, configs[0]))) if r and "params" in r}
differ = False
for key in runs[0][0]:
    ours = runs[0][0][key][3]
    if ours is not None and key in peer_params:
        differ |= int(ours) != peer_params[key]
        print("parameters %s/%s: coamd %d, peer %d%s" % (key[0], key[1], ours, peer_params[key],
                                                        "" if int(ours) == peer_params[key] else "  DIFFER"))

# Generation: per generated motion (the batch's time over its batch), the fastest peer setting,
# coamd's launches per masked-generation step, and what bounds the speed-up. The peer runs the
# same loop on the same networks, so coamd's GEMM count over the peer's time is the peer's rate.
# No implementation making coamd's launches and GEMMs can take less than the longer of
# launches x the cost of one launch (e2e_launch) and GEMM work / the FMA ceiling (ceiling/fma_peak,
# measured in each round): the peer's time over that is the largest speed-up within reach.
per_step, launches, flops = {}, {}, {}
for r in range(1, rounds + 1):
    for b in json.load(open("%s/bench-e2e-%d.json" % (build, r)))["benchmarks"]:
        if b.get("run_type", "iteration") == "iteration" and "launches_per_step" in b:
            op, preset = b["run_name"].split("/")[:2]
            key = (op[len("e2e_"):], preset)
            per_step[key], launches[key], flops[key] = b["launches_per_step"], b["launches"], b.get("gemm_gflop")
ceiling_files = ["%s/bench-ceiling-%d-%s.json" % (build, r, w) for r in range(1, rounds + 1)
                 for w in ("before", "after")]
ceilings = [b["GFLOPs"] for path in ceiling_files if os.path.exists(path)
            for b in json.load(open(path))["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
ceiling = max(ceilings) if ceilings else None  # the highest: the floors are then the lowest
launch_us = min([c[launch_key][0] * 1e3 / c[launch_key][1] for c, _ in runs if launch_key in c] or [None])
gen_rows = [("preset", "batch", "guidance", "coamd ms/motion", "peer ms/motion", "peer setting",
             "speed-up", "launches/step", "GEMM GFLOP/motion", "coamd GFLOP/s", "peer GFLOP/s",
             "launch floor ms", "GEMM floor ms", "bound")]
pct = lambda rate: " (%.0f %%)" % (100 * rate / ceiling) if ceiling else ""
for key in runs[0][0]:
    if not key[0].startswith("generate") or "_b" not in key[1]:
        continue
    preset, batch = key[1].rsplit("_b", 1)
    ours = median([c[key][0] for c, _ in runs if key in c]) / int(batch)
    medians = [median([p[i][key] for _, p in runs if key in p[i]]) for i in range(len(configs))]
    best = min((m, c) for m, c in zip(medians, configs) if m is not None) if any(medians) else None
    theirs = best[0] / int(batch) if best else None
    work = flops[key] / int(batch) if flops.get(key) else None  # GFLOP per motion
    launch_floor = launches[key] / int(batch) * launch_us * 1e-3 if launch_us and key in launches else None
    gemm_floor = work / ceiling * 1e3 if work and ceiling else None
    floor = max(launch_floor or 0, gemm_floor or 0)
    gen_rows.append((preset, batch, "guided" if key[0] == "generate_guided" else "none", "%.1f" % ours,
                     "%.1f" % theirs if best else "-", "torch " + best[1] if best else "-",
                     "%.2fx" % (theirs / ours) if best else "-",
                     "%.0f" % per_step[key] if key in per_step else "-",
                     "%.1f" % work if work else "-",
                     "%.0f%s" % (work / ours * 1e3, pct(work / ours * 1e3)) if work else "-",
                     "%.0f%s" % (work / theirs * 1e3, pct(work / theirs * 1e3)) if work and best else "-",
                     "%.1f" % launch_floor if launch_floor else "-", "%.1f" % gemm_floor if gemm_floor else "-",
                     "%.2fx" % (theirs / floor) if best and floor > 0 else "-"))
if len(gen_rows) > 1:
    print()
    print("generation of 196-frame motions (K = 12, Euler 32, CFG 4.5, random networks): speed-up = "
          "fastest peer setting / coamd per motion; GFLOP/s = coamd's GEMM work over each side's time "
          "(%% of the FMA ceiling, %s GFLOP/s); launch floor = launches x %s us per launch; GEMM floor "
          "= GEMM work at the ceiling; bound = peer / the larger floor, the most a speed-up with these "
          "launches and GEMMs can be" %
          ("%.0f" % ceiling if ceiling else "not measured", "%.1f" % launch_us if launch_us else "?"))
    widths = [max(len(r[i]) for r in gen_rows) for i in range(len(gen_rows[0]))]
    for i, r in enumerate(gen_rows):
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))
        if i == 0:
            print("  ".join("-" * w for w in widths))
    if ceilings and max(ceilings) > 1.2 * min(ceilings):
        print("WARNING: the FMA ceiling changed during the run (%.0f to %.0f GFLOP/s, before and after "
              "each round): the machine's speed changed under it, and its ratios and rates do not "
              "compare" % (min(ceilings), max(ceilings)))
if differ:
    sys.exit("bench_e2e.sh: the peer's parameter counts differ from coamd's (above)")
PY
