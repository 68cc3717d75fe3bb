#!/usr/bin/env bash
# Two builds of `danceformer generate` and `aubio beat` alternated on one song, in one run: the
# same-run baseline for a speed change (docs/PERFORMANCE.md).
#   scripts/bench_ab.sh OLD_BINARY NEW_BINARY [RUNS] [SONG]
# Prints each one's median wall and CPU time (scripts/bench_vs_aubio.sh's `measure`), the ratios
# against aubio, and whether the two dances are byte-identical. Both binaries get the bundled
# model by --model, so they need not sit in a checkout.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
old="$1" new="$2" runs="${3:-21}" song="${4:-$here/samples/sectoid_metal_madness_excerpt.ogg}"
model="$here/models/danceformer-default.dfm"
command -v aubio >/dev/null || { echo "needs aubio (Debian aubio-tools)" >&2; exit 1; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
source <(sed -n '/^measure()/,/^}/p' "$here/scripts/bench_vs_aubio.sh")
for ((i = 0; i < runs; i++)); do
  echo "old $(measure "$old" generate "$song" --model "$model" --seed 1 -o "$tmp/old.glb")"
  echo "new $(measure "$new" generate "$song" --model "$model" --seed 1 -o "$tmp/new.glb")"
  echo "aubio $(measure aubio beat "$song")"
done > "$tmp/runs"
median() { grep "^$1 " "$tmp/runs" | awk -v c="$2" '{print $c}' | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u '+%F %H:%M') UTC, $runs runs each, alternated"
for w in old new aubio; do
  printf '%-5s median wall %.4f s, CPU %.4f s\n' "$w" "$(median $w 2)" "$(median $w 3)"
done
printf 'ratio wall: old / aubio %.3f, new / aubio %.3f, new / old %.3f\n' \
  "$(echo "$(median old 2) / $(median aubio 2)" | bc -l)" "$(echo "$(median new 2) / $(median aubio 2)" | bc -l)" \
  "$(echo "$(median new 2) / $(median old 2)" | bc -l)"
if cmp -s "$tmp/old.glb" "$tmp/new.glb"; then echo "dances: byte-identical"; else echo "dances: differ"; fi
