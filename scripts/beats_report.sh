#!/usr/bin/env bash
# Scores our beat tracker and Debian's `aubio beat` (python3-aubio / aubio-tools) on the four
# Frets-on-Fire songs of ../shared/data/beats/fretsonfire, in the same run, with the same
# mir_eval port (`danceformer beats --estimate ... --reference ...`, beats before 5 s ignored).
# sectoid_metal_madness is scored against both of its reference files (its phase is ambiguous).
#
#   scripts/beats_report.sh [BUILD_DIR (default build)] [OUT.md (default: stdout only)]
# OURS_ARGS="--tightness 400 --offset -0.023" scores a non-default configuration of ours.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$root/build}
out=${2:-}
bin=$build/bin/danceformer
data=${DANCEFORMER_SHARED_DATA:-$root/../shared/data}/beats/fretsonfire
[[ -x $bin ]] || { echo "beats_report: $bin not built" >&2; exit 1; }
[[ -d $data ]] || { echo "beats_report: $data is absent" >&2; exit 1; }
command -v aubio >/dev/null || { echo "beats_report: aubio (python3-aubio / aubio-tools) is not installed" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

score() {  # est ref -> "F AMLt CMLt"
  "$bin" beats --estimate "$1" --reference "$2" 2>&1 >/dev/null |
    awk '/F-measure/{f=$2} /Any Metric Level Total/{a=$NF} /Correct Metric Level Total/{c=$NF} END{printf "%.3f %.3f %.3f", f, a, c}'
}

{
  echo "| song | reference | ours F | ours AMLt | ours CMLt | ours tempo | aubio F | aubio AMLt | aubio CMLt | aubio tempo |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
  for song in muldjord_chaos_god muldjord_mutilated_mime sectoid_escape_from_chaosland sectoid_metal_madness; do
    d=$data/$song
    # shellcheck disable=SC2086
    "$bin" beats "$d/song.ogg" -o "$tmp/$song.ours.txt" ${OURS_ARGS:-} 2>"$tmp/$song.ours.log"
    ours_bpm=$(sed -n 's/^tempo: \([0-9.]*\) BPM.*/\1/p' "$tmp/$song.ours.log")
    aubio beat "$d/song.ogg" 2>/dev/null | awk 'NF{print $1}' >"$tmp/$song.aubio.txt"
    aubio_bpm=$(awk 'NR>1{print $1-p} {p=$1}' "$tmp/$song.aubio.txt" | sort -g |
      awk '{d[NR]=$1} END{printf "%.1f", 60/d[int((NR+1)/2)]}')
    refs=("$d/beats.txt")
    [[ -f $d/beats_midi_grid.txt ]] && refs+=("$d/beats_midi_grid.txt")
    for ref in "${refs[@]}"; do
      read -r of oa oc <<<"$(score "$tmp/$song.ours.txt" "$ref")"
      read -r af aa ac <<<"$(score "$tmp/$song.aubio.txt" "$ref")"
      echo "| $song | $(basename "$ref") | $of | $oa | $oc | $ours_bpm | $af | $aa | $ac | $aubio_bpm |"
    done
  done
} | tee "${out:-/dev/null}"
