#!/usr/bin/env bash
# The evaluation suite end to end (issue 12): trains every network of one preset on one dataset
# (tools/train_default_model.sh's recipe: autoencoder, text encoder + recognizer, generator with its
# length predictor; then the evaluator, trained apart with its own seed), then writes every table:
#   table 1 + tables 7 and 8   coamd eval generation --ablations (its w/ MAR(J+B+M) row is table 1's
#                              CoAMD row), and the CFG / gamma sweep of the guided row
#   table 6                    coamd eval edit
#   tables 3 and 5             coamd eval recognition, coamd eval retrieval
# with each stage's wall time, into WORK_DIR/tables.md (and each table's JSON beside it).
#
#   benchmarks/quality/run.sh [WORK_DIR]           (default WORK_DIR: build/quality-<preset>)
#
# Environment: PRESET (tiny | small | paper, default tiny), DATA (a dataset directory, HumanML3D
# layout or Bandai-2; default: coamd synth --clips CLIPS --seed 1), CLIPS (2000), SCALE (step
# counts times SCALE, at least 10 each; 0.001 tries the pipeline in minutes), REPEATS (20),
# LIMIT (test entries, 0: all), SWEEP (1: the CFG x gamma sweep, 0: none), EVAL_ARGS (more flags of
# eval generation and eval edit, e.g. "--batch 4 --steps 2" for a tiny trial), COAMD (the binary).
#
#   CLIPS=80 SCALE=0.001 REPEATS=1 LIMIT=8 EVAL_ARGS="--batch 4 --steps 2 --ode-steps 2" benchmarks/quality/run.sh /tmp/q
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
preset=${PRESET:-tiny}
work=${1:-$root/build/quality-$preset}
coamd=${COAMD:-$root/build/coamd}
scale=${SCALE:-1}
repeats=${REPEATS:-20}
limit=${LIMIT:-0}
sweep=${SWEEP:-1}
steps() { awk -v n="$1" -v s="$scale" 'BEGIN { v = int(n * s); print (v < 10 ? 10 : v) }'; }

mkdir -p "$work"
# The networks of the bundle, by the default model's recipe; it records its stages' times.
OUT="$work/bundle" PRESET="$preset" COAMD="$coamd" SCALE="$scale" "$root/tools/train_default_model.sh" "$work/train"
data=${DATA:-$work/train/synth}
stages="$work/train/stages.tsv"
log="$work/train/train.log"
stage() {
  local name=$1 begin
  shift
  begin=$(date +%s)
  echo "+ $*" | tee -a "$log" >&2
  "$@" 2> >(grep -v '^step \|: repetition ' >&2)
  printf '%s\t%s\n' "$name" "$(( $(date +%s) - begin ))" >> "$stages"
}

stage evaluator "$coamd" train evaluator --data "$data" --preset "$preset" --steps "$(steps 2000)" --batch 32 --lr 1e-3 \
    --log "$work/evaluator.csv" --out "$work/evaluator.safetensors" > "$work/evaluator.txt"
# shellcheck disable=SC2206  # EVAL_ARGS is a list of flags
eval_args=(--data "$data" --evaluator "$work/evaluator.safetensors" --model "$work/bundle" --repeats "$repeats" --limit "$limit"
           ${EVAL_ARGS:-})
stage "eval generation --ablations" "$coamd" eval generation "${eval_args[@]}" --ablations \
    --json "$work/generation.json" > "$work/generation.md"
if [ "$sweep" = 1 ]; then
  stage "eval generation cfg x gamma" "$coamd" eval generation "${eval_args[@]}" --rows guided --cfg 1,2.5,4.5 \
      --gamma 0.5,1,2 --json "$work/sweep.json" > "$work/sweep.md"
fi
stage "eval edit" "$coamd" eval edit "${eval_args[@]}" --json "$work/edit.json" > "$work/edit.md"
mar_args=(--data "$data" --ckpt "$work/train/recognizer.safetensors" --limit "$limit")
stage "eval recognition" "$coamd" eval recognition "${mar_args[@]}" --json "$work/recognition.json" > "$work/recognition.md"
stage "eval retrieval" "$coamd" eval retrieval "${mar_args[@]}" --json "$work/retrieval.json" > "$work/retrieval.md"

{
  echo "# Quality of preset $preset on $data"
  echo
  echo "Step counts x$scale, $repeats repetitions, test entries: ${limit/#0/all}; $(date -u '+%Y-%m-%d %H:%M UTC')."
  echo
  echo "| stage | wall time (s) |"
  echo "|---|---|"
  awk -F'\t' '{ print "| " $1 " | " $2 " |"; total += $2 } END { print "| all | " total " |" }' "$stages"
  section() { if [ -f "$work/$2" ]; then echo; echo "## $1"; echo; grep -v '^wrote ' "$work/$2"; fi; }
  section "Generation: table 1 (w/ MAR(J+B+M) is CoAMD), tables 7 and 8" generation.md
  if [ "$sweep" = 1 ]; then section "CFG scale and gamma sweep" sweep.md; fi
  section "Editing: table 6" edit.md
  section "Recognition: table 3" recognition.md
  section "Retrieval: table 5" retrieval.md
} > "$work/tables.md"
echo "wrote $work/tables.md"
