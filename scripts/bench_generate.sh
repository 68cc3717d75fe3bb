#!/usr/bin/env bash
# Generation speed as a user waits for it (process start to file written), issue 8:
#   scripts/bench_generate.sh [BUILD_DIR] [RUNS]
# A 30-second song (the bundled example) and a 10-minute song (the example looped with ffmpeg)
# to .glb with the bundled model; the Curve-to-Frames baseline (a default-size model with random
# weights: its speed does not depend on the weights) generating the same 30 s at 60 fps, in the
# same run, as a ratio. Prints the median wall time of RUNS runs (default 5) and the peak RSS.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
runs="${2:-5}"
bin="$build/bin/danceformer"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
song30="$here/samples/sectoid_metal_madness_excerpt.ogg"
ffmpeg -v error -stream_loop 19 -i "$song30" -t 600 -c:a libvorbis -q:a 3 "$tmp/song600.ogg"
"$bin" generate --make-model "$tmp/c2f.dfm" --make-kind curve_to_frames --make-size default --seed 1 2>/dev/null

median_s() {  # command... -> median wall seconds over $runs runs
  local ts=()
  for ((i = 0; i < runs; i++)); do
    local t0 t1
    t0=$(date +%s.%N); "$@" >/dev/null 2>&1; t1=$(date +%s.%N)
    ts+=("$(echo "$t1 - $t0" | bc -l)")
  done
  printf '%s\n' "${ts[@]}" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'
}
peak_mb() { /usr/bin/time -f %M "$@" 2>&1 >/dev/null | tail -1 | awk '{printf "%.0f", $1/1024}'; }

t30=$(median_s "$bin" generate "$song30" -o "$tmp/d30.glb")
t600=$(median_s "$bin" generate "$tmp/song600.ogg" -o "$tmp/d600.glb")
tc2f=$(median_s "$bin" generate "$song30" --model "$tmp/c2f.dfm" --fps 60 -o "$tmp/c2f.glb")
m30=$(peak_mb "$bin" generate "$song30" -o "$tmp/d30.glb")
m600=$(peak_mb "$bin" generate "$tmp/song600.ogg" -o "$tmp/d600.glb")
mc2f=$(peak_mb "$bin" generate "$song30" --model "$tmp/c2f.dfm" --fps 60 -o "$tmp/c2f.glb")
"$bin" generate "$song30" -o "$tmp/d30.glb" 2>&1 | grep -i timing || true
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
printf '| run | median wall s (%d runs) | peak RSS MB |\n|---|---|---|\n' "$runs"
printf '| 30 s song -> .glb (DanceFormer, default model) | %.3f | %s |\n' "$t30" "$m30"
printf '| 10 min song -> .glb (DanceFormer, default model) | %.3f | %s |\n' "$t600" "$m600"
printf '| 30 s song -> .glb, Curve-to-Frames at 60 fps | %.3f | %s |\n' "$tc2f" "$mc2f"
printf 'ratio Curve-to-Frames / DanceFormer (30 s): %.2f\n' "$(echo "$tc2f / $t30" | bc -l)"
