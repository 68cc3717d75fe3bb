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
resume=()
ls "$out"/ckpt-*.dfckpt >/dev/null 2>&1 && resume=(--resume)
# The recipe (docs/TRAINING.md "Recipe"): normalised targets, mirrored dances, stage 1 without
# decoder feedback and with the motion loss, no dropout, frozen BatchNorm. VARIANT=curve_to_frames
# trains the Curve-to-Frames baseline by the same recipe and budget (into $build/c2f-run).
variant="${VARIANT:-kpm}"
[ "$variant" = curve_to_frames ] && out="$build/c2f-run"
"$bin" train --data "$data" --out "$out" --size default --variant "$variant" --stage both --steps "$steps" --until "$until" \
  --batch 8 --crop 32 --seed 1 --checkpoint-every 100 --val-every 1000 --log-every 50 \
  --lambda-adv 0.02 --lambda-motion 20 --dropout 0 --no-feedback \
  --threads "${DANCEFORMER_TRAIN_THREADS:-0}" "${resume[@]}"
[ "$variant" = curve_to_frames ] && exit 0
if [ -f "$out/model.dfm" ]; then
  cp "$out/model.dfm" "$here/models/danceformer-default.dfm"
  cp "$out/train.log" "$here/models/train.log"
fi
