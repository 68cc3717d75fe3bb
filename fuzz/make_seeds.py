#!/usr/bin/python3
"""Writes the seed corpora of the fuzz targets under fuzz/corpus/<name>/ (docs/HARDENING.md).

Usage: /usr/bin/python3 fuzz/make_seeds.py DANCEFORMER_BIN
Every seed is made from the project's own samples and fixture scripts (never ../shared/data)
and is a few KB at most. Needs Debian's python3-numpy (the fixture scripts) and ffmpeg (the
audio seeds, cut from samples/sectoid_metal_madness_excerpt.ogg). DANCEFORMER_BIN is any
build's CLI (it writes the BVH and our-JSON seeds with `convert`).
"""
import json
import math
import os
import struct
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORPUS = os.path.join(ROOT, "fuzz", "corpus")
CLI = sys.argv[1]


def out(name, file, data, limit=12288):
    d = os.path.join(CORPUS, name)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    assert len(data) <= limit, (name, file, len(data))
    with open(os.path.join(d, file), "wb") as f:
        f.write(data)


def run(*argv):
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


tmp = tempfile.mkdtemp()

# ---- our JSON: the example motion cut to 3 frames (compact), and as our writer prints it
ex = json.load(open(os.path.join(ROOT, "samples", "example_motion.json")))
for k in ("root_translation_m", "rotations_xyzw"):
    ex[k] = ex[k][:3]
ex["description"] = "3 frames of samples/example_motion.json"
small = os.path.join(tmp, "small.json")
with open(small, "w") as f:
    json.dump(ex, f, separators=(",", ":"))
out("json_motion", "example_3frames.json", open(small).read())
one = dict(ex)
for k in ("root_translation_m", "rotations_xyzw"):
    one[k] = ex[k][:1]
out("json_motion", "example_1frame.json", json.dumps(one, separators=(",", ":")))
run(CLI, "convert", small, os.path.join(tmp, "ours.json"))
out("json_motion", "written_by_convert.json", open(os.path.join(tmp, "ours.json")).read()[:8192]
    if os.path.getsize(os.path.join(tmp, "ours.json")) <= 8192 else json.dumps(one))

# ---- BVH: our writer's output of the 3 frames, and a hand-written minimal hierarchy
run(CLI, "convert", small, os.path.join(tmp, "ours.bvh"))
out("bvh", "written_by_convert.bvh", open(os.path.join(tmp, "ours.bvh")).read())
out("bvh", "minimal.bvh", """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 10 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 10 20 30
1 90 0 5 5 5 0 0 0
""")

# ---- PhantomDance: the fixture script's 4 frames, and 2 of them
run("/usr/bin/python3", os.path.join(ROOT, "tests", "fixtures", "make_phantomdance_fixture.py"), tmp)
pd = json.load(open(os.path.join(tmp, "motion.json")))
out("phantomdance", "fixture_4frames.json", json.dumps(pd, separators=(",", ":")))
for k in ("root_positions", "rotations"):
    pd[k] = pd[k][:2]
out("phantomdance", "fixture_2frames.json", json.dumps(pd, separators=(",", ":")))

# ---- AIST++: the fixture script's pickles (protocols 2 and 4 and 5, float64 and float32)
for proto, dtype in (("2", "float64"), ("4", "float64"), ("5", "float32")):
    d = os.path.join(tmp, "aist" + proto)
    os.makedirs(d)
    run("/usr/bin/python3", os.path.join(ROOT, "tests", "fixtures", "make_aist_fixture.py"), d, proto, dtype)
    out("aist", "fixture_p%s_%s.pkl" % (proto, dtype), open(os.path.join(d, "motion.pkl"), "rb").read())

# ---- Dance with Melody: config.json NUL skeletons.json (the harness's input layout), 3 frames of
# a standing dancer (23 points in cm, y up, the point order of src/data/dwm.h) plus a little sway.
STAND = {  # x (dancer's left is +x), y, z (forward)
    0: (-6, 165, 8), 1: (6, 165, 8), 2: (0, 100, 0),
    3: (-18, 145, 0), 4: (-22, 118, 0), 5: (-24, 104, 2), 6: (-25, 92, 4),
    7: (-9, 95, 0), 8: (-10, 52, 2), 9: (-10, 10, 0), 10: (-10, 4, -6), 11: (-10, 2, 14),
    12: (18, 145, 0), 13: (22, 118, 0), 14: (24, 104, 2), 15: (25, 92, 4),
    16: (9, 95, 0), 17: (10, 52, 2), 18: (10, 10, 0), 19: (10, 4, -6), 20: (10, 2, 14),
    21: (24, 100, 6), 22: (-26, 88, 6)}
frames, centers = [], []
for t in range(3):
    c = [3.0 * t, 0.0, 1.5 * t]
    centers.append(c)
    frames.append([[round(STAND[j][0] + math.sin(t + j) * 2, 2), round(STAND[j][1] - c[1], 2),
                    round(STAND[j][2] + math.cos(t + j), 2)] for j in range(23)])
skel = json.dumps({"length": 3, "center": centers, "skeletons": frames}, separators=(",", ":"))
out("dwm", "standing_3frames", json.dumps({"start_position": 10, "end_position": 13}) + "\0" + skel)
out("dwm", "no_config_3frames", skel)

# ---- dataset cache: the payload (after one non-'D' mode byte, see fuzz/dataset_fuzz.cpp) of a
# dataset with one pair of 2 beats / 1 segment / 2 frames, laid out as docs/DATA.md and
# src/data/dataset.cpp write it; and a whole file ('D' first) of the same.
def s(x):
    b = x.encode()
    return struct.pack("<Q", len(b)) + b


def pose(k):
    p = struct.pack("<3d", 0.0, 0.9 + 0.01 * k, 0.0)
    for j in range(24):
        p += struct.pack("<4d", 0.0, 0.0, 0.0, 1.0)
    return p


STEP = 53   # audio::kStepFeatureDim
CURVES = 99  # curves::kNumCurves
payload = s("bvh") + s("/data/in") + s("fps=30") + s("") + struct.pack("<Q", 0)
payload += struct.pack("<Q", 1) + s("/data/in/a.bvh") + struct.pack("<Qq", 1234, 1700000000000000000)
payload += struct.pack("<Q", 1)  # one pair
payload += s("a") + s("") + s("train") + s("/data/in/a.bvh") + s("/data/in/a.wav")
payload += struct.pack("<11d", 0, 1, 0, 0, 0.5, 0.6, 120, 1.0, 2.0, 0, 0)
payload += struct.pack("<Q2d", 2, 0.0, 0.5)                         # beat_times_s
payload += struct.pack("<Q", 2) + struct.pack("<%df" % (2 * STEP), *([0.25] * (2 * STEP)))
payload += struct.pack("<Q", 1) + struct.pack("<%df" % STEP, *([0.5] * STEP))
payload += struct.pack("<Q", 2) + pose(0) + pose(1)                 # key poses
payload += struct.pack("<Q", 1) + struct.pack("<%dd" % (7 * CURVES), *([0.0] * (7 * CURVES)))
payload += struct.pack("<d", 30.0) + struct.pack("<Q", 2) + pose(0) + pose(1)
out("dataset", "one_pair_payload", b"\x01" + payload)
out("dataset", "empty_payload", b"\x01" + s("dwm") + s("") + s("") + s("") + struct.pack("<QQQ", 0, 0, 0))


def fnv1a64(b):
    h = 14695981039346656037
    for x in b:
        h = ((h ^ x) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    return h


whole = b"DFDATA\r\n" + struct.pack("<IQ", 1, len(payload)) + payload + struct.pack("<Q", fnv1a64(payload))
out("dataset", "one_pair_file.dfdata", whole)

# ---- audio: 0.05-0.15 s of the sample song in each container libsndfile reads
song = os.path.join(ROOT, "samples", "sectoid_metal_madness_excerpt.ogg")
for fname, args in (("mono_8k_s16.wav", ["-ac", "1", "-ar", "8000", "-c:a", "pcm_s16le"]),
                    ("stereo_22k_u8.wav", ["-ac", "2", "-ar", "22050", "-c:a", "pcm_u8", "-t", "0.05"]),
                    ("mono_22k_f32.wav", ["-ac", "1", "-ar", "22050", "-c:a", "pcm_f32le", "-t", "0.05"]),
                    ("mono_8k.flac", ["-ac", "1", "-ar", "8000", "-c:a", "flac", "-t", "0.05"]),
                    ("mono_22k.ogg", ["-ac", "1", "-ar", "22050", "-c:a", "libvorbis", "-q:a", "0"]),
                    ("mono_48k.opus", ["-ac", "1", "-ar", "48000", "-c:a", "libopus", "-b:a", "16k"]),
                    ("mono_22k.mp3", ["-ac", "1", "-ar", "22050", "-c:a", "libmp3lame", "-b:a", "32k"])):
    dst = os.path.join(tmp, fname)
    argv = ["ffmpeg", "-nostdin", "-loglevel", "error", "-y", "-ss", "5", "-i", song, "-map_metadata", "-1"]
    if "-t" not in args:
        argv += ["-t", "0.15"]
    run(*(argv + args + [dst]))
    out("audio_decode", fname, open(dst, "rb").read())

# ---- model files: random-initialised "micro" networks (d 4, F 2) written by the CLI, the
# Curve-to-Frames kind (one network, ~9 KB) and the two-stage kind (24 joints x two stages: the
# one seed allowed up to 64 KB), plus the C2F file cut short (the harness fixes the CRC).
for kind in ("curve_to_frames", "danceformer"):
    dst = os.path.join(tmp, kind + ".dfm")
    run(CLI, "generate", "--make-model", dst, "--make-kind", kind, "--make-size", "micro", "--seed", "3")
    data = open(dst, "rb").read()
    out("model_file", "micro_" + kind + ".dfm", data, limit=65536)
    if kind == "curve_to_frames":
        out("model_file", "micro_cut.dfm", data[: len(data) // 2])

print("seeds written under", CORPUS)
