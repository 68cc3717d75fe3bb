#!/usr/bin/env python3
"""Markdown tables for docs/DATA.md from the JSON reports of `danceformer prepare`.

  danceformer prepare --format dwm DIR --retarget-only --report retarget.json
  danceformer prepare --format dwm DIR -o dwm.dfdata --split data/splits/dwm_split.json --report prepare.json
  scripts/data_report.py retarget.json prepare.json
"""
import json
import statistics
import sys


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 1
    rt = {r["name"]: r for r in json.load(open(sys.argv[1]))}
    prep = json.load(open(sys.argv[2]))
    pairs = {p["name"]: p for p in prep["pairs"]}

    print("| pair | style | frames | bone angle mean / p95 (deg) | position error mean / p95 (mm) | per-frame-scaled (mm) | floor shift, median (m) | floor drift removed (m) | drift left (m) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name in sorted(rt):
        r = rt[name]
        print(f"| {name} | {r['style']} | {r['frames']} | {r['mean_bone_angle_deg']:.2f} / {r['p95_bone_angle_deg']:.1f} | "
              f"{r['mean_position_error_mm']:.1f} / {r['p95_position_error_mm']:.0f} | "
              f"{r['mean_position_error_frame_scaled_mm']:.1f} | {r['floor_shift_m']:+.3f} | "
              f"{r['floor_drift_m']:.3f} | {r['residual_floor_drift_m']:.3f} |")
    for key, label in [("mean_bone_angle_deg", "bone angle (deg)"), ("mean_position_error_mm", "position error (mm)"),
                       ("mean_position_error_frame_scaled_mm", "per-frame-scaled error (mm)"),
                       ("floor_drift_m", "floor drift removed (m)"), ("residual_floor_drift_m", "floor drift left (m)")]:
        v = [r[key] for r in rt.values()]
        print(f"\n{label}: min {min(v):.2f}, median {statistics.median(v):.2f}, max {max(v):.2f}", end="")
    print("\n")
    bones = list(next(iter(rt.values()))["bone_angle_deg"].keys())
    print("Per bone, mean over the 34 sequences (deg): " +
          ", ".join(f"{b} {statistics.mean(r['bone_angle_deg'][b] for r in rt.values()):.2f}" for b in bones))
    joints = list(next(iter(rt.values()))["joint_error_mm"].keys())
    print("\nPer joint, mean over the 34 sequences (mm): " +
          ", ".join(f"{j} {statistics.mean(r['joint_error_mm'][j] for r in rt.values()):.1f}" for j in joints))

    print("\n| pair | split | tempo (BPM) | beats | scale | offset (s) | BC before | BC after | fit rot (deg) | fit FK (mm) | time (s) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in sorted(pairs):
        p = pairs[name]
        print(f"| {name} | {p['split']} | {p['tempo_bpm']:.1f} | {p['beats']} | {p['time_scale']:.4f} | {p['time_offset_s']:+.3f} | "
              f"{p['bc_before']:.3f} | {p['bc_after']:.3f} | {p['fit_rotation_mean_deg']:.2f} | {p['fit_fk_mean_mm']:.1f} | {p['seconds']:.1f} |")
    by_style = {}
    for p in pairs.values():
        by_style.setdefault(p["style"], []).append(p["time_scale"])
    print("\nScale median by style: " + ", ".join(
        f"{s} {statistics.median(v):.4f} (n={len(v)})" for s, v in sorted(by_style.items())) +
        f"; all {statistics.median(p['time_scale'] for p in pairs.values()):.4f}")
    bb = [p["bc_before"] for p in pairs.values()]
    ba = [p["bc_after"] for p in pairs.values()]
    up = sum(a > b for a, b in zip(ba, bb))
    print(f"\nBC mean before {statistics.mean(bb):.3f}, after {statistics.mean(ba):.3f}; higher after in {up} of {len(ba)} pairs")
    print(f"\nKept {prep['kept']} of {prep['found']} pairs in {prep['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
