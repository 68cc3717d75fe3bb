#!/usr/bin/env python3
"""Left/right evidence for Dance with Melody (docs/DATA.md §2): how much each sequence turns
clockwise vs anticlockwise seen from above, under the reading side A (points 3-11) = right,
side B (12-20) = left in the data's right-handed y-up frame. Waltzes are dominated by natural
(clockwise, right) turns; a mirrored reading would flip every sign.

  /usr/bin/python3 scripts/data_turns.py [../shared/data/dance_with_melody]
"""
import glob
import json
import os
import sys

import numpy as np


def main() -> int:
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "../../shared/data/dance_with_melody")
    totals = {}
    for d in sorted(glob.glob(os.path.join(root, "DANCE_*"))):
        j = json.load(open(os.path.join(d, "skeletons.json")))
        w = np.array(j["skeletons"]) + np.array(j["center"])[:, None, :]
        lateral = w[:, 16] - w[:, 7]  # right hip -> left hip
        ang = np.unwrap(np.arctan2(lateral[:, 2], lateral[:, 0]))
        # A positive rotation about +y (anticlockwise from above) decreases atan2(z, x).
        ccw = -np.diff(ang)
        a, c = np.degrees(ccw[ccw > 0].sum()), np.degrees(-ccw[ccw < 0].sum())
        name = os.path.basename(d)
        style = name.split("_")[1]
        t = totals.setdefault(style, [0.0, 0.0, 0, 0])
        t[0] += a
        t[1] += c
        t[2] += 1
        t[3] += c > a
        print(f"{name}: anticlockwise {a:.0f} deg, clockwise {c:.0f} deg, net clockwise {c - a:+.0f}")
    for s, (a, c, n, cw) in totals.items():
        print(f"{s}: anticlockwise {a:.0f}, clockwise {c:.0f}; {cw} of {n} net clockwise")
    return 0


if __name__ == "__main__":
    sys.exit(main())
