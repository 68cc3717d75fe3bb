#!/usr/bin/env python3
"""Where a dance's speed minima sit relative to the music beats, for diagnosing BC (not the
metric: `danceformer evaluate` computes BC, docs/METRICS.md). For each row of the clips that
`evaluate --data ... --dump DIR` wrote: forward kinematics of the dumped rotations and root,
the mean joint speed, Gaussian-smoothed (sigma 1/12 s, as the bc01 measure), its local minima;
then for every beat of DIR/beats (0.5 s from either end) the signed time to the nearest
minimum. Prints the median offset, the share within 50 ms, the paper's per-beat BC term
exp(-d^2 / (2 * 0.05^2)) averaged, and a histogram from -0.25 to +0.25 s in 50 ms bins. At each
clip's own frame rate (the dancers' 24.6 fps, the model's 60).

  /usr/bin/python3 scripts/minima_offsets.py DUMP_DIR ROW [ROW ...]
"""
import glob
import json
import os
import sys

import numpy as np


def rotation_matrices(q):
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def joint_positions(clip):
    parents = clip["skeleton"]["parents"]
    offsets = np.array(clip["skeleton"]["rest_offsets_m"])
    rot = rotation_matrices(np.array(clip["rotations_xyzw"], dtype=float))
    root = np.array(clip["root_translation_m"], dtype=float)
    frames, joints = rot.shape[:2]
    world = np.zeros((frames, joints, 3, 3))
    pos = np.zeros((frames, joints, 3))
    for j in range(joints):
        p = parents[j]
        if p < 0:
            world[:, j] = rot[:, j]
            pos[:, j] = root + offsets[j]
        else:
            world[:, j] = world[:, p] @ rot[:, j]
            pos[:, j] = pos[:, p] + np.einsum("tab,b->ta", world[:, p], offsets[j])
    return pos


def minima_s(pos, fps):
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=2).mean(axis=1) * fps
    sigma = fps / 12
    k = np.arange(-int(3 * sigma) - 1, int(3 * sigma) + 2)
    g = np.exp(-k * k / (2 * sigma * sigma))
    s = np.convolve(speed, g / g.sum(), mode="same")
    idx = [i for i in range(1, len(s) - 1) if s[i] < s[i - 1] and s[i] <= s[i + 1]]
    return (np.array(idx, dtype=float) + 0.5) / fps  # a speed sample sits between two frames


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    dump = sys.argv[1]
    for row in sys.argv[2:]:
        offsets = []
        files = sorted(glob.glob(os.path.join(dump, row, "*.json")))
        if not files:
            sys.exit(f"{dump}/{row}: no clips")
        for f in files:
            name = os.path.basename(f)[:-5]
            clip = json.load(open(f))
            pos = joint_positions(clip)
            fps = clip["fps"]
            m = minima_s(pos, fps)
            beats = np.atleast_1d(np.loadtxt(os.path.join(dump, "beats", name + ".txt")))
            beats = beats[(beats > 0.5) & (beats < len(pos) / fps - 0.5)]
            for b in beats:
                if len(m):
                    offsets.append(m[np.argmin(np.abs(m - b))] - b)
        d = np.array(offsets)
        hist, _ = np.histogram(d, bins=np.arange(-0.25, 0.2501, 0.05))
        print(f"{row:16s} beats {len(d)}  median {np.median(d):+.3f} s  within 50 ms {np.mean(np.abs(d) < 0.05):.2f}  "
              f"mean exp(-d^2/2/0.05^2) {np.mean(np.exp(-d * d / (2 * 0.05 ** 2))):.3f}  histogram {hist.tolist()}")


if __name__ == "__main__":
    main()
