#!/usr/bin/env bash
# A 30 s dance, process start to file written, against `aubio beat` on the same file, in one run
# (issue 17): scripts/bench_vs_aubio.sh [BUILD_DIR] [RUNS] [SONG]
# The two commands alternate RUNS times (default 11); prints each one's median wall time and
# the ratio, the Python module's time for the same dance (process start to file, and a second
# dance in the same process, the model already loaded), the generate timing line and the load.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
runs="${2:-11}"
song="${3:-$here/samples/sectoid_metal_madness_excerpt.ogg}"
bin="$build/bin/danceformer"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
command -v aubio >/dev/null || { echo "needs aubio (Debian aubio-tools)" >&2; exit 1; }

now() { date +%s.%N; }
declare -a tg ta tp
py=()
if [[ -e "$build/python" ]] && /usr/bin/python3 -c "import numpy" 2>/dev/null; then
  py=(env PYTHONPATH="$build/python" /usr/bin/python3 -c "import danceformer, sys; danceformer.generate(sys.argv[1], seed=1).save(sys.argv[2])")
fi
for ((i = 0; i < runs; i++)); do
  t0=$(now); "$bin" generate "$song" --seed 1 -o "$tmp/d.glb" >/dev/null 2>&1; t1=$(now)
  aubio beat "$song" >/dev/null 2>&1; t2=$(now)
  tg+=("$(echo "$t1 - $t0" | bc -l)"); ta+=("$(echo "$t2 - $t1" | bc -l)")
  if ((${#py[@]})); then
    t3=$(now); "${py[@]}" "$song" "$tmp/p.glb" >/dev/null 2>&1; t4=$(now)
    tp+=("$(echo "$t4 - $t3" | bc -l)")
  fi
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
mg=$(median "${tg[@]}"); ma=$(median "${ta[@]}")
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "song: $song ($(ffprobe -v error -show_entries format=duration -of csv=p=0 "$song" 2>/dev/null || echo ?) s)"
printf '| what | median wall s (%d runs, alternated) |\n|---|---|\n' "$runs"
printf '| `danceformer generate SONG --seed 1 -o d.glb` (process start to file) | %.3f |\n' "$mg"
printf '| `aubio beat SONG` | %.3f |\n' "$ma"
printf '| ratio generate / aubio beat | %.2f |\n' "$(echo "$mg / $ma" | bc -l)"
if ((${#tp[@]})); then
  printf '| Python `danceformer.generate(SONG, seed=1).save("d.glb")` (process start to file) | %.3f |\n' "$(median "${tp[@]}")"
  env PYTHONPATH="$build/python" /usr/bin/python3 - "$song" "$tmp/q.glb" <<'PY'
import sys, time, danceformer
t0 = time.perf_counter(); danceformer.generate(sys.argv[1], seed=1).save(sys.argv[2]); t1 = time.perf_counter()
danceformer.generate(sys.argv[1], seed=2).save(sys.argv[2]); t2 = time.perf_counter()
print(f"| Python, in process: first dance {t1 - t0:.3f} s, a second one (model kept) {t2 - t1:.3f} s | |")
PY
fi
"$bin" generate "$song" --seed 1 -o "$tmp/d.glb" 2>&1 | grep -i timing || true
