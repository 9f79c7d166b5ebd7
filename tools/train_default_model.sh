#!/usr/bin/env bash
# Trains the default model bundle (model/) from nothing but this repository: procedural clips from
# `coamd synth` with a fixed seed, then the autoencoder, the recognizer (text encoder + MAR) and the
# generator (with its length predictor), each with a fixed seed, packed by `coamd bundle`.
#
#   tools/train_default_model.sh [WORK_DIR]      (default WORK_DIR: build/default-model)
#
# Every step is deterministic on a given OpenCL device, so the same device type and build give
# the same bytes; model/README.md states the device, the time it took and the files' digests.
# COAMD (the coamd binary, default build/coamd), OUT (the bundle directory, default model/) and CFG
# (the bundle's CFG scale, default 2), and AE_WIDTH (the tiny autoencoder's channels, default 256)
# may be overridden; SCALE=0.1 runs a tenth of every step count (at least 10), for trying the
# recipe. benchmarks/quality/run.sh runs the same recipe with PRESET (default tiny), DATA (a dataset
# directory instead of the procedural one) and CLIPS (procedural clips, default 2000).
# WORK_DIR/stages.tsv gets each step's name and wall time in seconds.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$root/build/default-model}
coamd=${COAMD:-$root/build/coamd}
out=${OUT:-$root/model}
scale=${SCALE:-1}
preset=${PRESET:-tiny}
clips=${CLIPS:-2000}
# tiny's 64-channel autoencoder loses which hand moves (a left-hand wave decodes with both wrists
# 225-330 mm off); 256 channels with tiny's 64 latent channels keep the generator at tiny.
ae_size=()
[ "$preset" = tiny ] && ae_size=(--width "${AE_WIDTH:-256}")
steps() { awk -v n="$1" -v s="$scale" 'BEGIN { v = int(n * s); print (v < 10 ? 10 : v) }'; }

mkdir -p "$work"
log="$work/train.log"
: > "$log"
: > "$work/stages.tsv"
# Each command's summary lines go to the log; per-step progress goes to the CSV logs (--log).
run() { echo "+ $*" | tee -a "$log"; "$@" 2>&1 | grep -v '^step ' | tee -a "$log"; }
# run, timed as stage NAME.
stage() {
  local name=$1 begin
  shift
  begin=$(date +%s)
  run "$@"
  printf '%s\t%s\n' "$name" "$(( $(date +%s) - begin ))" >> "$work/stages.tsv"
}

start=$(date +%s)
data=${DATA:-$work/synth}
if [ -z "${DATA:-}" ]; then
  rm -rf "$work/synth"
  stage "procedural data" "$coamd" synth --out "$work/synth" --clips "$clips" --seed 1
fi
stage autoencoder "$coamd" train ae --data "$data" --preset "$preset" "${ae_size[@]}" --seed 1 --steps "$(steps 8000)" --batch 32 --window 64 \
    --lr 1e-3 --warmup 300 --schedule cosine --ema 0.999 --log "$work/ae.csv" --out "$work/ae.safetensors"
stage recognizer "$coamd" train recognizer --data "$data" --preset "$preset" --seed 1 --steps "$(steps 1500)" --batch 32 \
    --lr 5e-4 --warmup 100 --schedule cosine --dropout 0 --log "$work/recognizer.csv" --out "$work/recognizer.safetensors"
rm -rf "$work/generator.safetensors.cache"
stage generator "$coamd" train generator --data "$data" --ae "$work/ae.safetensors" --text "$work/recognizer.safetensors" \
    --preset "$preset" --seed 1 --steps "$(steps 6000)" --batch 32 --lr 5e-4 --warmup 300 --schedule cosine \
    --ema-decay 0.999 --eval-every 1000 --eval-samples 64 --log "$work/generator.csv" --out "$work/generator.safetensors"
# The bundle samples at CFG 2 unless told otherwise: on this recipe's model the paper's 4.5
# stretches raised arms and doubles FID (model/README.md measures 2, 2.5 and 4.5). CFG overrides it.
stage bundle "$coamd" bundle --ae "$work/ae.safetensors" --recognizer "$work/recognizer.safetensors" \
    --generator "$work/generator.safetensors" --cfg "${CFG:-2}" --out "$out"
echo "trained in $(( $(date +%s) - start )) s" | tee -a "$log"
(cd "$out" && sha256sum ae.safetensors recognizer.safetensors generator.safetensors) | tee -a "$log"
