#!/usr/bin/env python3
"""Posture of a dance: the forward (+) / backward (-) lean of body segments against the vertical.

    scripts/torso_lean.py DANCE.glb [DANCE2.glb ...]

Reads each .glb with ../shared/tools/dance_quality.py (the project-independent glTF sampler of
dance_check.py), samples it at 30 fps and prints per file the median over frames (and the 10th /
90th percentiles for the torso) of the angle in degrees between a segment and the vertical,
signed along the figure's facing direction (forward = (L_Hip - R_Hip) x up, as dance_check.py's
heading): torso = pelvis -> neck, pelvis -> spine3, spine3 -> neck, neck -> head; and the root
rotation's own tilt (its rotated y axis in the plane of its facing). The retargeted dancers
(`danceformer convert --from dwm PAIR out.glb`) are the reference (docs/GENERATE.md).
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "tools"))
import dance_quality as dq  # noqa: E402
import gltf_fk  # noqa: E402


def lean_deg(P, fwd, a, b):
    d = P[:, b] - P[:, a]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.degrees(np.arctan2((d * fwd).sum(1), d[:, 1]))


def main(paths):
    if not paths:
        sys.exit(__doc__)
    up = np.array([0.0, 1.0, 0.0])
    for path in paths:
        _, P, Q = dq.load_glb(path, fps=30)
        fwd = np.cross(P[:, 1] - P[:, 2], up)
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        torso = lean_deg(P, fwd, 0, 12)
        R = gltf_fk.quat_to_mat(Q[:, 0])
        y, z = R[:, :, 1], R[:, :, 2].copy()
        z[:, 1] = 0
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        tilt = np.degrees(np.arctan2((y * z).sum(1), y[:, 1]))
        parts = " ".join(f"{n} {np.median(lean_deg(P, fwd, a, b)):6.1f}"
                         for n, a, b in (("pelvis-spine3", 0, 9), ("spine3-neck", 9, 12), ("neck-head", 12, 15)))
        print(f"{os.path.basename(path):34s} torso {np.median(torso):6.1f} (p10 {np.percentile(torso, 10):6.1f}, "
              f"p90 {np.percentile(torso, 90):6.1f})  {parts}  root tilt {np.median(tilt):6.1f}")


if __name__ == "__main__":
    main(sys.argv[1:])
