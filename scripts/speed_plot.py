#!/usr/bin/env python3
"""Plots the mean joint speed (pelvis-relative, heading removed; ../shared/tools/dance_quality.py
joint_speed) of one or more .glb dances over a time window as an SVG, with the beats as ticks.

  /usr/bin/python3 scripts/speed_plot.py OUT.svg --from 8 --to 16 [--beats BEATS.txt] \
      LABEL=DANCE.glb [LABEL2=DANCE2.glb ...]

Needs numpy and ../shared/tools (dance_quality.py, gltf_fk.py). docs/EVALUATION.md uses it."""
import argparse
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "shared", "tools"))
import numpy as np  # noqa: E402
import dance_quality as dq  # noqa: E402

COLOURS = ["#888888", "#d62728", "#1f77b4", "#2ca02c"]


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("dances", nargs="+", help="LABEL=FILE.glb")
    ap.add_argument("--from", dest="t0", type=float, default=0.0)
    ap.add_argument("--to", dest="t1", type=float, default=8.0)
    ap.add_argument("--beats")
    a = ap.parse_args(argv)
    fps = 60.0
    series = []
    for spec in a.dances:
        label, path = spec.split("=", 1)
        t, P, _ = dq.load_glb(path, fps)
        v = dq.joint_speed(dq.normalized_pose(P), fps).mean(axis=1)  # dance_check.py "limb"
        keep = (t >= a.t0) & (t <= a.t1)
        series.append((label, t[keep], v[keep], float(v.mean())))
    vmax = max(float(s[2].max()) for s in series) * 1.1
    W, H, L, B = 800, 260, 50, 30
    x = lambda tt: L + (tt - a.t0) / (a.t1 - a.t0) * (W - L - 10)
    y = lambda vv: H - B - vv / vmax * (H - B - 10)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="11">',
           f'<rect width="{W}" height="{H}" fill="white"/>']
    if a.beats:
        for line in open(a.beats):
            f = line.split("#")[0].split()
            if f and a.t0 <= float(f[0]) <= a.t1:
                out.append(f'<line x1="{x(float(f[0])):.1f}" y1="10" x2="{x(float(f[0])):.1f}" y2="{H - B}" stroke="#dddddd"/>')
    out.append(f'<line x1="{L}" y1="{H - B}" x2="{W - 10}" y2="{H - B}" stroke="black"/>')
    out.append(f'<line x1="{L}" y1="10" x2="{L}" y2="{H - B}" stroke="black"/>')
    for k in range(int(np.ceil(a.t0)), int(a.t1) + 1):
        out.append(f'<text x="{x(k):.1f}" y="{H - B + 14}" text-anchor="middle">{k} s</text>')
    for vv in np.arange(0, vmax, 0.5 if vmax > 1.5 else 0.25):
        out.append(f'<text x="{L - 4}" y="{y(vv) + 4:.1f}" text-anchor="end">{vv:.2f}</text>')
    out.append(f'<text x="12" y="{H / 2}" transform="rotate(-90 12 {H / 2})" text-anchor="middle">m/s</text>')
    for i, (label, t, v, mean) in enumerate(series):
        c = COLOURS[i % len(COLOURS)]
        pts = " ".join(f"{x(tt):.1f},{y(vv):.1f}" for tt, vv in zip(t, v))
        out.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.5"/>')
        out.append(f'<text x="{L + 10 + 260 * i}" y="22" fill="{c}">{label} (song mean {mean:.2f} m/s)</text>')
    out.append("</svg>")
    with open(a.out + ".tmp", "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(a.out + ".tmp", a.out)


if __name__ == "__main__":
    main(sys.argv[1:])
