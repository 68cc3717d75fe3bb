#!/usr/bin/env python3
"""Writes a model file whose stage 1 comes from one model file and stage 2 from another.

    scripts/merge_stages.py STAGE1.dfm STAGE2.dfm OUT.dfm

The default model's recipe trains stage 2 in a run of its own (models/README.md: without the
adversarial term, which raised stage 2's validation L2 from 0.064 to 0.093). Stage 1's network,
feature and target statistics (stage1, stats1, targets1) come from STAGE1, stage 2's (stage2,
stats2, targets2, curve_offsets) from STAGE2; the notes name both. Both must be two-stage models without
discriminators. Layout: src/model/model_file.h (header JSON with the config and the tensor
list, float32 data in list order, CRC-32 of everything before it). Standard library only; the
output is verified by `danceformer generate` loading it.
"""
import json
import os
import struct
import sys
import zlib


def read(path):
    b = open(path, "rb").read()
    if b[:8] != b"DFMODEL\x1a":
        sys.exit(f"{path}: not a danceformer model file")
    if zlib.crc32(b[:-4]) != struct.unpack("<I", b[-4:])[0]:
        sys.exit(f"{path}: bad checksum")
    version, flags, hlen = struct.unpack_from("<IIQ", b, 8)
    if flags & 1:
        sys.exit(f"{path}: has discriminators (use scripts/model_from_checkpoint.py first)")
    header = json.loads(b[24:24 + hlen].decode("utf-8"))
    if header["config"].get("kind") != "danceformer":
        sys.exit(f"{path}: not a two-stage model")
    pos, tensors = 24 + hlen, {}
    for t in header["tensors"]:
        n = 4
        for d in t["shape"]:
            n *= d
        tensors[t["name"]] = (t, b[pos:pos + n])
        pos += n
    if pos != len(b) - 4:
        sys.exit(f"{path}: {len(b) - 4 - pos} unexpected bytes")
    return version, header, tensors


def main(p1, p2, out):
    v1, h1, t1 = read(p1)
    v2, h2, t2 = read(p2)
    if v1 != v2:
        sys.exit(f"{p1} and {p2}: file versions differ ({v1}, {v2})")
    # Stage 2 is conditioned on key poses in stage 1's encoding and normalisation; the feature
    # scope is one field for both stages.
    for key, default in (("key_pose_frame", "world"), ("rotation_signs", "as_given"), ("feature_scope", "dataset"), ("targets1", None)):
        if h1["config"].get(key, default) != h2["config"].get(key, default):
            sys.exit(f"{p1} and {p2}: '{key}' differs (one value for both stages)")
    cfg = dict(h1["config"])
    for key in ("stage2", "stats2", "targets2", "curve_offsets"):
        if key in h2["config"]:
            cfg[key] = h2["config"][key]
        else:
            cfg.pop(key, None)
    cfg["notes"] = f"stage 1: {h1['config'].get('notes', '')} | stage 2: {h2['config'].get('notes', '')}"
    names, data = [], []
    for t in h1["tensors"]:
        src = t2 if t["name"].startswith("stage2.") else t1
        if t["name"] not in src:
            sys.exit(f"{p2}: no tensor {t['name']}")
        spec, chunk = src[t["name"]]
        if spec["shape"] != t["shape"]:
            sys.exit(f"{t['name']}: shapes differ ({t['shape']} vs {spec['shape']})")
        names.append(spec)
        data.append(chunk)
    header = {"config": cfg, "tensors": names}
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    # Spaces after the JSON (still valid JSON) so that the weights start 64-byte aligned, as the
    # project's own writer does (model_file_to_bytes): the loader then maps them without a copy.
    h += b" " * ((-(24 + len(h))) % 64)
    body = b"DFMODEL\x1a" + struct.pack("<IIQ", v1, 0, len(h)) + h + b"".join(data)
    body += struct.pack("<I", zlib.crc32(body))
    open(out + ".tmp", "wb").write(body)
    os.replace(out + ".tmp", out)
    print(f"{out}: stage 1 of {p1}, stage 2 of {p2} ({len(names)} tensors, {len(body)} bytes)")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
