#!/usr/bin/env bash
# Speed of the music front end on one core: decode + resample + beats + features of a 3-minute
# MP3 as a multiple of real time, beside Debian's `aubio beat` on the same file in the same run.
# The MP3 is made here with ffmpeg from a Frets-on-Fire song (never committed).
#
#   scripts/bench_audio.sh [BUILD_DIR (default build)]
# Reports CPU time (user + sys, what one core spends; the machine may be shared) and wall time.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$root/build}
data=${DANCEFORMER_SHARED_DATA:-$root/../shared/data}/beats/fretsonfire
song=${BENCH_SONG:-$data/muldjord_chaos_god/song.ogg}
for t in "$build/bin/bench_audio" "$build/bin/danceformer"; do [[ -x $t ]] || { echo "bench_audio: $t not built" >&2; exit 1; }; done
command -v ffmpeg >/dev/null || { echo "bench_audio: needs ffmpeg" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mp3=$tmp/song3min.mp3
ffmpeg -v error -y -i "$song" -t 180 -c:a libmp3lame -b:a 192k "$mp3"
dur=$(ffprobe -v error -show_entries format=duration -of csv=p=0 "$mp3")
one_core=(taskset -c 0)
command -v taskset >/dev/null || one_core=()
echo "file: 3-minute MP3 ($dur s, 44.1 kHz stereo, 192 kb/s) from $(basename "$(dirname "$song")")"

# 1. Google Benchmark, in process (CPU time per iteration)
DANCEFORMER_BENCH_AUDIO=$mp3 "${one_core[@]}" "$build/bin/bench_audio" --benchmark_min_time=3 \
  --benchmark_format=console 2>/dev/null | grep -E "^(BM_|Benchmark|-)"

# 2. Whole processes, ours (danceformer features = decode + resample + beats + features) and
#    aubio beat, best of 3 runs each, CPU = user + sys.
measure() {  # label cmd... -> prints label, cpu, wall, x real time (CPU)
  local label=$1; shift
  local best_cpu=999999 best_wall=0
  for _ in 1 2 3; do
    /usr/bin/time -f "%U %S %e" -o "$tmp/time" "${one_core[@]}" "$@" >/dev/null 2>"$tmp/err" || { cat "$tmp/err" >&2; exit 1; }
    read -r u s e <"$tmp/time"
    cpu=$(awk -v u="$u" -v s="$s" 'BEGIN{print u+s}')
    if awk -v a="$cpu" -v b="$best_cpu" 'BEGIN{exit !(a<b)}'; then best_cpu=$cpu; best_wall=$e; fi
  done
  awk -v l="$label" -v c="$best_cpu" -v w="$best_wall" -v d="$dur" \
    'BEGIN{printf "| %s | %.2f s | %.2f s | %.0fx | %.0fx |\n", l, c, w, d/c, d/w}'
  echo "$best_cpu" >"$tmp/$label.cpu"
}
echo
echo "| process (one core) | CPU | wall | x real time (CPU) | x real time (wall) |"
echo "|---|---|---|---|---|"
measure danceformer "$build/bin/danceformer" features "$mp3" -o "$tmp/f.json"
measure aubio aubio beat "$mp3"
awk -v a="$(cat "$tmp/danceformer.cpu")" -v b="$(cat "$tmp/aubio.cpu")" \
  'BEGIN{printf "\nratio: danceformer features is %.1fx as fast as aubio beat (CPU time)\n", b/a}'
