#!/usr/bin/env python3
"""Splits an NPSS-like score into its rotation and root-travel parts, for diagnosis (not the
metric: `danceformer evaluate` computes NPSS, docs/METRICS.md). Per dimension the official
definition: the power spectrum Re(FFT)^2 over time normalised to 1, its CDF, the EMD (L1 of the
CDFs) against the reference's, averaged with the reference's total power as weights; here over
the 24 x 4 rotation quaternion components and, separately, the 3 zero-start root translation
components, of the clips `evaluate --data ... --dump DIR` wrote.

  /usr/bin/python3 scripts/npss_parts.py DUMP_DIR ROW [ROW ...]
"""
import json
import os
import sys

import numpy as np


def emd(g, r):
    t = min(len(g), len(r))
    g, r = g[:t], r[:t]
    gp = np.real(np.fft.fft(g, axis=0)) ** 2
    rp = np.real(np.fft.fft(r, axis=0)) ** 2
    w = rp.sum(0)
    gn = gp / np.maximum(gp.sum(0), 1e-12)
    rn = rp / np.maximum(w, 1e-12)
    return np.abs(np.cumsum(gn, 0) - np.cumsum(rn, 0)).sum(0), w


def main(argv):
    if len(argv) < 2:
        sys.exit(__doc__)
    dump, rows = argv[0], argv[1:]
    names = sorted(f[:-5] for f in os.listdir(os.path.join(dump, "ground_truth")) if f.endswith(".json"))
    load = lambda row, n: json.load(open(os.path.join(dump, row, n + ".json")))
    for row in rows:
        rot = [0.0, 0.0]
        root = [0.0, 0.0]
        for n in names:
            g, r = load(row, n), load("ground_truth", n)
            e, w = emd(np.array(g["rotations_xyzw"]).reshape(-1, 96), np.array(r["rotations_xyzw"]).reshape(-1, 96))
            rot[0] += (e * w).sum()
            rot[1] += w.sum()
            gt, rt = np.array(g["root_translation_m"]), np.array(r["root_translation_m"])
            e, w = emd(gt - gt[0], rt - rt[0])
            root[0] += (e * w).sum()
            root[1] += w.sum()
        print(f"{row}: rotations {rot[0] / rot[1]:.1f}, root travel {root[0] / root[1]:.1f} ({len(names)} clips)")


if __name__ == "__main__":
    main(sys.argv[1:])
