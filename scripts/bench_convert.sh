#!/usr/bin/env bash
# convert speed as a user waits for it (process start to file written), issue 2:
#   scripts/bench_convert.sh [BUILD_DIR] [RUNS]
# Makes a 3-minute, 60 fps AIST++-style pickle (10 800 frames of smooth synthetic motion, with
# Debian's python3-numpy) and times `danceformer convert motion.pkl out.glb` against `cp` of the
# same file in the same run: median of RUNS runs (default 11): wall from bash's EPOCHREALTIME
# around /usr/bin/time (which gives CPU, 10 ms resolution, and the peak RSS).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$here/build}"
runs="${2:-11}"
bin="$build/bin/danceformer"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
/usr/bin/python3 - "$tmp/motion.pkl" <<'PY'
import pickle, sys
import numpy as np
n = 3 * 60 * 60
t = np.arange(n)[:, None] / 60.0
k = np.arange(72)[None, :]
poses = (0.4 * np.sin(2 * np.pi * (0.5 + 0.03 * k) * t + k)).astype(np.float32)
trans = np.stack([np.sin(t[:, 0] * 0.3), 0.9 + 0.05 * np.sin(t[:, 0] * 4), np.cos(t[:, 0] * 0.2)], 1).astype(np.float32)
with open(sys.argv[1], "wb") as f:
    pickle.dump({"smpl_poses": poses, "smpl_trans": trans, "smpl_scaling": np.array([1.0], np.float32),
                 "smpl_loss": 0.0}, f, protocol=4)
PY
median() {  # label command... -> "label wall_s cpu_s maxrss_MB" (medians over $runs runs)
  local label=$1; shift
  for ((i = 0; i < runs; i++)); do
    rm -f "$tmp/out.glb" "$tmp/copy.bin"
    local t0=$EPOCHREALTIME
    /usr/bin/time -f "%U %S %M" -o "$tmp/t.txt" "$@" >/dev/null 2>&1
    local t1=$EPOCHREALTIME
    echo "$(echo "$t1 - $t0" | bc -l) $(cat "$tmp/t.txt")"
  done > "$tmp/runs.txt"
  local w c m
  w=$(awk '{print $1}' "$tmp/runs.txt" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  c=$(awk '{print $2 + $3}' "$tmp/runs.txt" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  m=$(awk '{print $4}' "$tmp/runs.txt" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}')
  printf '| %s | %.4f | %.2f | %.0f |\n' "$label" "$w" "$c" "$(echo "$m / 1024" | bc -l)"
}
echo "load: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
echo "input: $(du -h "$tmp/motion.pkl" | cut -f1) pickle, 10800 frames"
printf '| command (median of %d) | wall s | CPU s | peak RSS MB |\n|---|---|---|---|\n' "$runs"
conv=$(median "danceformer convert motion.pkl out.glb" "$bin" convert "$tmp/motion.pkl" "$tmp/out.glb")
copy=$(median "cp motion.pkl (baseline)" cp "$tmp/motion.pkl" "$tmp/copy.bin")
ver=$(median "danceformer --version (process start)" "$bin" --version)
printf '%s\n%s\n%s\n' "$conv" "$copy" "$ver"
w1=$(echo "$conv" | awk -F'|' '{print $3}'); w2=$(echo "$copy" | awk -F'|' '{print $3}')
printf 'ratio convert / cp (wall): %.0f\n' "$(echo "$w1 / $w2" | bc -l)"
"$bin" convert "$tmp/motion.pkl" "$tmp/out.glb" && ls -la "$tmp/out.glb" | awk '{print "output:", $5, "bytes"}'
