#!/usr/bin/env python3
"""Writes the model file held in a training checkpoint, without the discriminators.

    scripts/model_from_checkpoint.py CKPT.dfckpt OUT.dfm

Used to ship a model from a chosen step of a run (models/README.md). Layouts:
src/train/checkpoint.h (section 2 is a model file) and src/model/model_file.h.
Standard library only; the output is verified by `danceformer generate` loading it.
"""
import json
import struct
import sys
import zlib


def main(ckpt_path, out_path):
    b = open(ckpt_path, "rb").read()
    if b[:8] != b"DFCKPT\x1a\n":
        sys.exit(f"{ckpt_path}: not a danceformer checkpoint")
    if zlib.crc32(b[:-4]) != struct.unpack("<I", b[-4:])[0]:
        sys.exit(f"{ckpt_path}: bad checksum")
    off = 12
    sections = []
    for _ in range(5):
        (n,) = struct.unpack_from("<Q", b, off)
        off += 8
        sections.append(b[off:off + n])
        off += n
    m = sections[1]
    if m[:8] != b"DFMODEL\x1a":
        sys.exit(f"{ckpt_path}: section 2 is not a model file")
    version, flags, hlen = struct.unpack_from("<IIQ", m, 8)
    header = json.loads(m[24:24 + hlen].decode("utf-8"))
    pos = 24 + hlen
    keep, data = [], []
    for t in header["tensors"]:
        count = 1
        for d in t["shape"]:
            count *= d
        chunk = m[pos:pos + 4 * count]
        pos += 4 * count
        if not (t["name"].startswith("disc1.") or t["name"].startswith("disc2.")):
            keep.append(t)
            data.append(chunk)
    if pos != len(m) - 4:
        sys.exit(f"{ckpt_path}: model section has {len(m) - 4 - pos} unexpected bytes")
    header["tensors"] = keep
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    body = b"DFMODEL\x1a" + struct.pack("<IIQ", version, flags & ~1, len(h)) + h + b"".join(data)
    body += struct.pack("<I", zlib.crc32(body))
    tmp = out_path + ".tmp"
    open(tmp, "wb").write(body)
    import os
    os.replace(tmp, out_path)
    state = json.loads(sections[0].decode("utf-8"))
    print(f"{out_path}: model of step {state['step']} ({len(keep)} tensors, {len(body)} bytes)")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
