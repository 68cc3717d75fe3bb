#!/usr/bin/env bash
# Renders the retargeting figure of docs/DATA.md: observed Dance with Melody points vs the
# retargeted SMPL skeleton for a few frames of one pair, recompressed with ffmpeg (the built-in
# encoder writes uncompressed PNG).
#   scripts/data_retarget_figure.sh [BUILD_DIR] [PAIR] [FRAMES]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
pair="${2:-DANCE_W_1}"
frames="${3:-200,500,800,1100}"
data="$root/../shared/data/dance_with_melody"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/src"
ln -s "$data/$pair" "$tmp/src/$pair"
"$build/bin/danceformer" prepare --format dwm "$tmp/src" --retarget-only \
  --preview-dir "$tmp/png" --preview-frames "$frames" > "$tmp/table.txt"
cat "$tmp/table.txt"
ffmpeg -loglevel error -y -i "$tmp/png/$pair.png" -compression_level 100 "$tmp/out.png"
mkdir -p "$root/docs/img"
mv "$tmp/out.png" "$root/docs/img/dwm_retarget_${pair}.png"
ls -l "$root/docs/img/dwm_retarget_${pair}.png"
