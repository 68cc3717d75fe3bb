#!/usr/bin/env bash
# Trains the default model (models/danceformer-default.dfm) on the project's train split of
# Dance with Melody, on the CPU, in resumable chunks (docs/TRAINING.md, models/README.md).
#
#   scripts/train_default.sh [BUILD_DIR] [STEPS] [CHUNK_UNTIL]
#
# Re-running it continues the run from its newest valid checkpoint (--resume); CHUNK_UNTIL stops
# the run at that step (a chunk) without changing the learning-rate schedule of STEPS.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build-train}"
steps="${2:-3000}"
until="${3:-$steps}"
bin="$build/bin/danceformer"
data="$build/dwm.dfdata"
out="$build/default-run"
shared="${DANCEFORMER_SHARED_DATA:-$here/../shared/data}"

if [ ! -f "$data" ]; then
  "$bin" prepare --format dwm "$shared/dance_with_melody" -o "$data" --split "$here/data/splits/dwm_split.json"
fi
# The recipe (docs/TRAINING.md "Recipe"): normalised targets, mirrored dances, song-scoped
# features, stage 1 without decoder feedback and with the motion loss, no dropout, frozen
# BatchNorm, also on the every-2nd-beat key grids; stage 2 in a run of its
# own without the adversarial term (it raised stage 2's val L2 from 0.064 to 0.093), the two
# stages then merged into one model file and its energy calibrated on the train split. VARIANT=curve_to_frames trains the Curve-to-Frames
# baseline by the same recipe and budget (into $build/c2f-run). Each run resumes from its newest
# checkpoint when re-run.
train() {  # OUT_DIR, then extra options
  local dir="$1"; shift
  local resume=()
  ls "$dir"/ckpt-*.dfckpt >/dev/null 2>&1 && resume=(--resume)
  "$bin" train --data "$data" --out "$dir" --size default --steps "$steps" --until "$until" \
    --batch 8 --crop 32 --seed 1 --checkpoint-every 100 --val-every 1000 --log-every 50 \
    --lambda-motion "${LAMBDA_MOTION:-20}" --dropout 0 --no-feedback --threads "${DANCEFORMER_TRAIN_THREADS:-0}" "$@" "${resume[@]}"
}
if [ "${VARIANT:-kpm}" = curve_to_frames ]; then
  train "$build/c2f-run" --variant curve_to_frames --lambda-adv 0.02
  exit 0
fi
train "$out" --stage 1 --lambda-adv 0.02 --key-grids 2
train "$build/stage2-run" --stage 2 --lambda-adv 0
if [ -f "$out/model.dfm" ] && [ -f "$build/stage2-run/model.dfm" ]; then
  python3 "$here/scripts/merge_stages.py" "$out/model.dfm" "$build/stage2-run/model.dfm" \
    "$here/models/danceformer-default.dfm"
  # The energy calibration of stage 1's amplitude, fitted on the train split (docs/MODEL.md).
  "$bin" calibrate --data "$data" --model "$here/models/danceformer-default.dfm" --split train \
    -o "$here/models/danceformer-default.dfm" 2> "$build/calibrate.log"
  cat "$out/train.log" "$build/stage2-run/train.log" "$build/calibrate.log" > "$here/models/train.log"
fi
