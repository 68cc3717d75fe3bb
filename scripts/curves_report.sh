#!/usr/bin/env bash
# The curve-fitting report of docs/CURVES.md: every Dance with Melody pair of a prepared training
# set (retargeted to SMPL, time-aligned, beats tracked on the whole song: docs/DATA.md) refitted
# with `danceformer fit DATASET --pair NAME --baselines`, which scores three interpolations of
# the same key poses against the dense motion: TCB (the fit), Catmull-Rom with the inner knots
# fitted (t = c = b = 0) and linear (root lerp, rotation slerp). Prints a Markdown table.
#
#   scripts/curves_report.sh [BUILD_DIR (build)] [DATASET.dfdata] [OUT_DIR (a temporary one)]
#
# Without DATASET (or when it does not exist) the set is made first with `danceformer prepare`
# (about a minute of CPU) into OUT_DIR/dwm.dfdata. FIT_ARGS adds options to every fit
# (e.g. FIT_ARGS="--threads 2"). The per-pair reports stay in OUT_DIR when it is given;
# TABLE_ONLY=1 makes the table from the reports already in OUT_DIR without fitting again.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$root/build}
dataset=${2:-}
out=${3:-}
bin=$build/bin/danceformer
shared=${DANCEFORMER_SHARED_DATA:-$root/../shared/data}
pairs_dir=$shared/dance_with_melody
[[ -x $bin ]] || { echo "curves_report: $bin not built" >&2; exit 1; }
[[ -d $pairs_dir ]] || { echo "curves_report: $pairs_dir is absent" >&2; exit 1; }
command -v python3 >/dev/null || { echo "curves_report: python3 is needed for the table" >&2; exit 1; }
if [[ -z $out ]]; then
  out=$(mktemp -d)
  trap 'rm -rf "$out"' EXIT
fi
mkdir -p "$out"
if [[ ${TABLE_ONLY:-0} == 1 ]]; then
  :
elif [[ -z $dataset || ! -f $dataset ]]; then
  dataset=${dataset:-$out/dwm.dfdata}
  echo "curves_report: preparing $dataset" >&2
  "$bin" prepare --format dwm "$pairs_dir" -o "$dataset" --split "$root/data/splits/dwm_split.json" >&2
fi

[[ ${TABLE_ONLY:-0} == 1 ]] || for d in "$pairs_dir"/*/; do
  name=$(basename "$d")
  [[ -f $d/skeletons.json ]] || continue
  # shellcheck disable=SC2086
  "$bin" fit "$dataset" --pair "$name" -o "$out/$name.curves.json" --report "$out/$name.report.json" \
    --baselines ${FIT_ARGS:-} 2>"$out/$name.log" || { cat "$out/$name.log" >&2; exit 1; }
done

python3 - "$out" <<'EOF'
import glob, json, os, statistics, sys
rows = []
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*.report.json"))):
    with open(path) as f:
        rows.append(json.load(f))
if not rows:
    sys.exit("curves_report: no reports")
M = ("tcb", "catmull_rom", "linear")
def name(r):
    return r["motion"].rsplit(" pair ", 1)[-1]
def fk(r, m, k="mean"):
    return r["errors"][m]["fk_joint_position_mm"][k]
print("| pair | beats | frames | FK mean (mm) TCB / CR / linear | TCB FK p95 / max (mm) "
      "| rotation mean (deg) TCB / CR / linear | root mean (mm) TCB / CR / linear "
      "| TCB fit wall / CPU (s) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|")
for r in rows:
    e = r["errors"]
    print(f"| {name(r)} | {r['num_beats']} | {e['tcb']['frames']} "
          f"| **{fk(r, 'tcb'):.2f}** / {fk(r, 'catmull_rom'):.2f} / {fk(r, 'linear'):.1f} "
          f"| {fk(r, 'tcb', 'p95'):.1f} / {fk(r, 'tcb', 'max'):.0f} "
          f"| {e['tcb']['joint_rotation_deg']['mean']:.3f} / "
          f"{e['catmull_rom']['joint_rotation_deg']['mean']:.3f} / "
          f"{e['linear']['joint_rotation_deg']['mean']:.2f} "
          f"| {e['tcb']['root_position_mm']['mean']:.2f} / "
          f"{e['catmull_rom']['root_position_mm']['mean']:.2f} / "
          f"{e['linear']['root_position_mm']['mean']:.1f} "
          f"| {r['fit']['time_s']:.2f} / {r['fit']['cpu_s']:.2f} |")
print()
print("Over the pairs (frame-weighted mean of the per-pair means; median; worst pair):")
print()
print("| method | root mean (mm) | rotation mean (deg) | FK mean (mm) | FK median of pairs (mm) "
      "| FK worst pair (mm) | pairs where TCB is lower (FK mean) |")
print("|---|---:|---:|---:|---:|---:|---:|")
frames = [r["errors"]["tcb"]["frames"] for r in rows]
for m in M:
    def wmean(key):
        return sum(r["errors"][m][key]["mean"] * n for r, n in zip(rows, frames)) / sum(frames)
    fks = [r["errors"][m]["fk_joint_position_mm"]["mean"] for r in rows]
    worst = max(rows, key=lambda r: r["errors"][m]["fk_joint_position_mm"]["mean"])
    wins = "" if m == "tcb" else str(sum(
        r["errors"]["tcb"]["fk_joint_position_mm"]["mean"] < r["errors"][m]["fk_joint_position_mm"]["mean"]
        for r in rows)) + f" of {len(rows)}"
    print(f"| {m} | {wmean('root_position_mm'):.2f} | {wmean('joint_rotation_deg'):.3f} "
          f"| {wmean('fk_joint_position_mm'):.2f} | {statistics.median(fks):.2f} "
          f"| {max(fks):.2f} ({name(worst)}) | {wins} |")
under = sum(r["errors"]["tcb"]["fk_joint_position_mm"]["mean"] < 10 for r in rows)
tt = sum(r["fit"]["time_s"] for r in rows)
tc = sum(r["fit"]["cpu_s"] for r in rows)
print()
print(f"TCB FK mean under 10 mm in {under} of {len(rows)} pairs. TCB fit time in all: {tt:.1f} s "
      f"wall, {tc:.1f} s CPU for {sum(frames)} frames ({tt / sum(frames) * 4500:.2f} s wall, "
      f"{tc / sum(frames) * 4500:.2f} s CPU per 3 minutes at 25 fps; huber_k "
      f"{rows[0]['fit'].get('huber_k', 0)}, {rows[0]['fit']['threads']} threads).")
EOF
