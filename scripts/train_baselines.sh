#!/usr/bin/env bash
# Trains the evaluation table's systems (docs/EVALUATION.md) one after the other, each with the
# same data and budget, differing only in the variant / attention mask:
#
#   scripts/train_baselines.sh [BUILD_DIR] [DATA] [NAMES...]
#
#   danceformer      --variant kpm    --attention learned   (the model: KPM + learned local mask)
#   kpm_linear       --variant linear --attention learned   (Table 2: KPM -> Linear)
#   kpm_gnn          --variant gnn    --attention learned   (Table 2: KPM -> GNN)
#   attn_global      --variant kpm    --attention global    (Table 3)
#   attn_local       --variant kpm    --attention local     (Table 3)
#   attn_gaussian    --variant kpm    --attention gaussian  (Table 3)
#   curve_to_frames  --variant curve_to_frames              (Curve-to-Frames, 60 fps poses)
#
# Budget of every run: --size default --steps 1000 --batch 8 --crop 32 --seed 1 --threads 1,
# under nice -n 5 (the machine is shared). Output: BUILD_DIR/baselines/<name>/model.dfm (and its
# train.log, checkpoints). Resumable: a finished run (model.dfm present) is skipped, an
# interrupted one continues from its newest valid checkpoint (--resume).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build-eval}"
data="${2:-$here/build/dwm.dfdata}"
shift $(( $# >= 2 ? 2 : $# ))
bin="${DANCEFORMER_BIN:-$build/bin/danceformer}"
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(danceformer kpm_linear kpm_gnn attn_global attn_local attn_gaussian curve_to_frames)

args_for() {
  case "$1" in
    danceformer) echo "--variant kpm --attention learned" ;;
    kpm_linear) echo "--variant linear --attention learned" ;;
    kpm_gnn) echo "--variant gnn --attention learned" ;;
    attn_global) echo "--variant kpm --attention global" ;;
    attn_local) echo "--variant kpm --attention local" ;;
    attn_gaussian) echo "--variant kpm --attention gaussian" ;;
    curve_to_frames) echo "--variant curve_to_frames --attention learned" ;;
    *) echo "unknown baseline '$1'" >&2; return 1 ;;
  esac
}

[ -x "$bin" ] || { echo "no danceformer binary at $bin (build it first)" >&2; exit 1; }
[ -f "$data" ] || { echo "no prepared dataset at $data (danceformer prepare ...)" >&2; exit 1; }
for name in "${names[@]}"; do
  variant_args="$(args_for "$name")"
  out="$build/baselines/$name"
  if [ -f "$out/model.dfm" ]; then
    echo "== $name: done ($out/model.dfm)"
    continue
  fi
  mkdir -p "$out"
  echo "== $name: training ($variant_args) -> $out"
  # shellcheck disable=SC2086
  nice -n 5 "$bin" train --data "$data" --out "$out" --size default --steps 1000 --batch 8 --crop 32 \
    --seed 1 --threads 1 --checkpoint-every 100 --log-every 50 $variant_args --resume \
    2>>"$out/stderr.log"
done
