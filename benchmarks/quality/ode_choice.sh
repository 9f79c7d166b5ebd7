#!/usr/bin/env bash
# The flow ODE's default by measurement (issue 11): the same prompts, seed and noise generated with
# Euler and Heun at several step counts, each against a reference solved with many Heun steps.
# Per setting: head evaluations per prediction, wall time per motion (the command's time over the
# prompts, model loading included; the fastest of ROUNDS rounds, each round running every setting
# once, so that a busy spell of a shared machine does not fall on one setting only), and the joint-position error against the reference's motion
# (mean over prompts, frames and joints of the per-joint distance; and the worst prompt's mean).
# Guided by default (the default loop); GENERATE_ARGS adds flags (e.g. --no-guidance).
#
#   benchmarks/quality/ode_choice.sh [WORK_DIR]     (default build/ode-choice)
#
# Environment: COAMD (the binary, default build/coamd), ROUNDS (3), PROMPTS (8, at most 8), FRAMES (196), SEED (1),
# SETTINGS ("euler:4 euler:8 euler:16 euler:32 heun:2 heun:4 heun:8 heun:16 heun:32"),
# REFERENCE (heun:64), GENERATE_ARGS.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
work=${1:-$root/build/ode-choice}
coamd=${COAMD:-$root/build/coamd}
settings=${SETTINGS:-euler:4 euler:8 euler:16 euler:32 heun:2 heun:4 heun:8 heun:16 heun:32}
reference=${REFERENCE:-heun:64}
mkdir -p "$work"
printf '%s\n' "a person walks forward" "a person raises the left hand" "a person jumps" \
  "a person runs forward" "a person turns around" "a person waves the right hand" \
  "a person kicks with the left leg" "a person raises the right hand" | head -n "${PROMPTS:-8}" >"$work/prompts.txt"
for ((round = 1; round <= ${ROUNDS:-3}; ++round)); do
  for setting in $reference $settings; do
    solver=${setting%%:*} steps=${setting##*:}
    [[ -f $work/$solver-$steps.time$round ]] && continue  # a rerun keeps what an earlier one timed
    [[ $round -gt 1 && $setting == "$reference" ]] && continue
    start=$(date +%s.%N)
    "$coamd" generate --prompts-file "$work/prompts.txt" --frames "${FRAMES:-196}" --seed "${SEED:-1}" --quiet \
      --ode "$solver" --ode-steps "$steps" ${GENERATE_ARGS:-} -o "$work/$solver-$steps.npy" >"$work/$solver-$steps.log"
    echo "$(date +%s.%N) - $start" | bc >"$work/$solver-$steps.time$round"
  done
done
/usr/bin/python3 - "$work" "${ROUNDS:-3}" "$reference" $settings <<'PY'
import glob
import sys
import numpy as np

work, rounds, reference, settings = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
prompts = open("%s/prompts.txt" % work).read().split("\n")[:-1]
load = lambda s: [np.load("%s/%s_%d.npy" % (work, s.replace(":", "-"), i + 1)) for i in range(len(prompts))]
ref = load(reference)
print("reference %s; %d prompts of %d frames; s per motion: the fastest of %s rounds"
      % (reference, len(prompts), ref[0].shape[0], rounds))
print("| solver | steps | head evaluations | s per motion | joint error vs reference, mm (mean / worst prompt) |")
print("|---|---|---|---|---|")
for s in settings:
    solver, steps = s.split(":")
    seconds = min(float(open(t).read()) for t in glob.glob("%s/%s-%s.time*" % (work, solver, steps))) / len(prompts)
    errors = [np.linalg.norm(m - r, axis=-1).mean() * 1000 for m, r in zip(load(s), ref)]
    evals = int(steps) * (2 if solver == "heun" else 1)
    print("| %s | %s | %d | %.2f | %.1f / %.1f |" % (solver, steps, evals, seconds, np.mean(errors), max(errors)))
PY
