#!/usr/bin/env bash
# Scores our beat tracker, the same tracker with librosa 0.10.2's exact settings (`--librosa`)
# and Debian's `aubio beat` (aubio-tools) on the four Frets-on-Fire songs of
# ../shared/data/beats/fretsonfire, in the same run, with the same mir_eval port
# (`danceformer beats --estimate EST --reference REF`: 70 ms F-measure window, beats before 5 s
# ignored). sectoid_metal_madness is also scored against beats_midi_grid.txt (its phase is
# ambiguous, see the note in its beats.txt); the mean row is over the four beats.txt rows.
#
#   scripts/beats_report.sh [BUILD_DIR (default build)] [OUT.md (default: stdout only)]
# OURS_ARGS="--tightness 100" scores another configuration of ours in the "ours" columns.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$root/build}
out=${2:-}
bin=$build/bin/danceformer
data=${DANCEFORMER_SHARED_DATA:-$root/../shared/data}/beats/fretsonfire
[[ -x $bin ]] || { echo "beats_report: $bin not built" >&2; exit 1; }
[[ -d $data ]] || { echo "beats_report: $data is absent" >&2; exit 1; }
command -v aubio >/dev/null || { echo "beats_report: aubio (aubio-tools) is not installed" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

score() {  # est ref -> "F AMLt"
  "$bin" beats --estimate "$1" --reference "$2" 2>&1 >/dev/null |
    awk '/F-measure/{f=$2} /Any Metric Level Total/{a=$NF} END{printf "%.3f %.3f", f, a}'
}
track() {  # song label args... -> beat file, prints the tempo
  local song=$1 label=$2; shift 2
  "$bin" beats "$data/$song/song.ogg" -o "$tmp/$song.$label.txt" "$@" 2>"$tmp/$song.$label.log"
  sed -n 's/^tempo: \([0-9.]*\) BPM.*/\1/p' "$tmp/$song.$label.log"
}

{
  echo "| song | reference | ours F | ours AMLt | ours BPM | librosa F | librosa AMLt | librosa BPM | aubio F | aubio AMLt | aubio BPM |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|"
  for song in muldjord_chaos_god muldjord_mutilated_mime sectoid_escape_from_chaosland sectoid_metal_madness; do
    d=$data/$song
    # shellcheck disable=SC2086
    ours_bpm=$(track "$song" ours ${OURS_ARGS:-})
    lib_bpm=$(track "$song" librosa --librosa)
    aubio beat "$d/song.ogg" 2>/dev/null | awk 'NF{print $1}' >"$tmp/$song.aubio.txt"
    # aubio beat prints no tempo: the median inter-beat interval
    aubio_bpm=$(awk 'NR>1{print $1-p} {p=$1}' "$tmp/$song.aubio.txt" | sort -g |
      awk '{d[NR]=$1} END{printf "%.1f", 60/d[int((NR+1)/2)]}')
    refs=("$d/beats.txt")
    [[ -f $d/beats_midi_grid.txt ]] && refs+=("$d/beats_midi_grid.txt")
    for ref in "${refs[@]}"; do
      read -r of oa <<<"$(score "$tmp/$song.ours.txt" "$ref")"
      read -r lf la <<<"$(score "$tmp/$song.librosa.txt" "$ref")"
      read -r af aa <<<"$(score "$tmp/$song.aubio.txt" "$ref")"
      echo "| $song | $(basename "$ref") | $of | $oa | $ours_bpm | $lf | $la | $lib_bpm | $af | $aa | $aubio_bpm |"
    done
  done
} >"$tmp/table.md"
awk -F'|' '$3 ~ /beats.txt/ {n++; for (c = 4; c <= 12; c++) s[c] += $c}
  {print}
  END {printf "| **mean** | beats.txt |"; for (c = 4; c <= 12; c++) printf " %s |", ((c - 4) % 3 == 2) ? "" : sprintf("%.3f", s[c] / n); print ""}' \
  "$tmp/table.md" | tee "${out:-/dev/null}"
