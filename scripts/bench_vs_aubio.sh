#!/usr/bin/env bash
# A 30 s dance, process start to file written, against `aubio beat` on the same file, in one run
# (issue 17): scripts/bench_vs_aubio.sh [BUILD_DIR] [RUNS] [SONG]
# The commands alternate RUNS times (default 11); prints each one's median wall and CPU time
# (/usr/bin/time) and the ratios, the Python module's time for the same dance (process start to
# file; and in one process a first and a second dance, the model already loaded), the generate
# timing line and the load.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
runs="${2:-11}"
song="${3:-$here/samples/sectoid_metal_madness_excerpt.ogg}"
bin="$build/bin/danceformer"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
command -v aubio >/dev/null || { echo "needs aubio (Debian aubio-tools)" >&2; exit 1; }

# wall and CPU (user + sys) seconds of one run of a command, as "wall cpu": the wall time from
# bash's microsecond clock around the run, the CPU time from the subshell's `times` (its
# children's user and sys, in ms). /usr/bin/time's %e has 10 ms steps (a tenth of a dance).
measure() {
  local t0=$EPOCHREALTIME out
  out=$("$@" >/dev/null 2>&1; times)
  local t1=$EPOCHREALTIME
  echo "$out" | awk -v a="$t0" -v b="$t1" 'NR == 2 {
      split($1, u, "m"); split($2, s, "m"); sub("s", "", u[2]); sub("s", "", s[2])
      printf "%.4f %.4f\n", b - a, u[1] * 60 + u[2] + s[1] * 60 + s[2] }'
}
declare -a gw gc aw ac pw pc
py=()
if [[ -e "$build/python" ]] && /usr/bin/python3 -c "import numpy" 2>/dev/null; then
  py=(env PYTHONPATH="$build/python" /usr/bin/python3 -c "import danceformer, sys; danceformer.generate(sys.argv[1], seed=1).save(sys.argv[2])")
fi
for ((i = 0; i < runs; i++)); do
  read -r w c < <(measure "$bin" generate "$song" --seed 1 -o "$tmp/d.glb"); gw+=("$w"); gc+=("$c")
  read -r w c < <(measure aubio beat "$song"); aw+=("$w"); ac+=("$c")
  if ((${#py[@]})); then
    read -r w c < <(measure "${py[@]}" "$song" "$tmp/p.glb"); pw+=("$w"); pc+=("$c")
  fi
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
mg=$(median "${gw[@]}"); ma=$(median "${aw[@]}"); cg=$(median "${gc[@]}"); ca=$(median "${ac[@]}")
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "song: $song ($(ffprobe -v error -show_entries format=duration -of csv=p=0 "$song" 2>/dev/null || echo ?) s)"
printf '| what | median wall s | median CPU s (user + sys) |\n|---|---|---|\n'
printf '| `danceformer generate SONG --seed 1 -o d.glb` (process start to file) | %.4f | %.4f |\n' "$mg" "$cg"
printf '| `aubio beat SONG` | %.4f | %.4f |\n' "$ma" "$ca"
printf '| ratio generate / aubio beat | %.3f | %.3f |\n' "$(echo "$mg / $ma" | bc -l)" "$(echo "$cg / $ca" | bc -l)"
echo "($runs runs of each, alternated)"
if ((${#pw[@]})); then
  printf '| Python `danceformer.generate(SONG, seed=1).save("d.glb")` (process start to file) | %.4f | %.4f |\n' \
    "$(median "${pw[@]}")" "$(median "${pc[@]}")"
  env PYTHONPATH="$build/python" /usr/bin/python3 - "$song" "$tmp/q.glb" <<'PY'
import sys, time, danceformer
t0 = time.perf_counter(); danceformer.generate(sys.argv[1], seed=1).save(sys.argv[2]); t1 = time.perf_counter()
danceformer.generate(sys.argv[1], seed=2).save(sys.argv[2]); t2 = time.perf_counter()
print(f"Python, in process: first dance {t1 - t0:.3f} s, a second one (model kept) {t2 - t1:.3f} s (wall)")
PY
fi
"$bin" generate "$song" --seed 1 -o "$tmp/d.glb" 2>&1 | grep -i timing || true
