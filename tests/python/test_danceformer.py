"""The Python module `danceformer` as installed, run by CTest (python.pytest) with
PYTHONPATH at the test prefix's dist-packages: the same dance as the installed
`danceformer generate --seed 1` (joints within 1 mm, read from its .glb by the small glTF sampler
below, independent of the project's code), what it reports, and bad input raising the
module's exceptions with the command line's messages."""
import json
import os
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

import danceformer

PREFIX = Path(os.environ.get("DANCEFORMER_TEST_PREFIX", ""))
SOURCE = Path(os.environ.get("DANCEFORMER_SOURCE_DIR", Path(__file__).resolve().parents[2]))
SONG = SOURCE / "samples" / "sectoid_metal_madness_excerpt.ogg"


def cli():
    exe = PREFIX / "bin" / "danceformer"
    if not exe.exists():
        pytest.skip("DANCEFORMER_TEST_PREFIX/bin/danceformer is missing (ctest installs it)")
    return exe


def run_cli(*args):
    env = {k: v for k, v in os.environ.items() if k != "DANCEFORMER_MODEL"}
    return subprocess.run([str(cli()), *map(str, args)], capture_output=True, text=True, env=env)


# ---- A minimal glTF 2.0 reader: the skin joints' world positions at the animation's keys. ----

def read_glb(path):
    data = Path(path).read_bytes()
    magic, _, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF"
    off, doc, binary = 12, None, None
    while off < length:
        size, kind = struct.unpack_from("<II", data, off)
        chunk = data[off + 8 : off + 8 + size]
        off += 8 + size
        if kind == 0x4E4F534A:
            doc = json.loads(chunk)
        elif kind == 0x004E4942:
            binary = chunk
    return doc, binary


def accessor(doc, binary, i):
    a = doc["accessors"][i]
    view = doc["bufferViews"][a["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a["type"]]
    assert a["componentType"] == 5126  # float
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    stride = view.get("byteStride", 4 * width)
    raw = np.frombuffer(binary, dtype="<f4", count=(a["count"] - 1) * stride // 4 + width, offset=start)
    return np.stack([raw[k * stride // 4 : k * stride // 4 + width] for k in range(a["count"])]).astype(np.float64)


def quat_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def glb_joint_positions(path):
    """(key times, positions (keys, joints, 3), joint names) of a .glb whose tracks all share one key set."""
    doc, binary = read_glb(path)
    nodes = doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    anim = doc["animations"][0]
    tracks, times = {}, None
    for ch in anim["channels"]:
        s = anim["samplers"][ch["sampler"]]
        assert s.get("interpolation", "LINEAR") == "LINEAR"
        t = accessor(doc, binary, s["input"])[:, 0]
        times = t if times is None else times
        assert len(t) == len(times) and np.allclose(t, times)
        tracks[(ch["target"]["node"], ch["target"]["path"])] = accessor(doc, binary, s["output"])
    joints = doc["skins"][0]["joints"]
    out = np.zeros((len(times), len(joints), 3))
    for k in range(len(times)):
        world = {}

        def transform(i):
            if i in world:
                return world[i]
            n = nodes[i]
            tr = tracks.get((i, "translation"))
            ro = tracks.get((i, "rotation"))
            t = tr[k] if tr is not None else np.array(n.get("translation", [0, 0, 0]), float)
            q = ro[k] if ro is not None else np.array(n.get("rotation", [0, 0, 0, 1]), float)
            m = np.eye(4)
            m[:3, :3] = quat_matrix(q) * np.array(n.get("scale", [1, 1, 1]), float)
            m[:3, 3] = t
            world[i] = transform(parent[i]) @ m if i in parent else m
            return world[i]

        for j, node in enumerate(joints):
            out[k, j] = transform(node)[:3, 3]
    return times, out, [nodes[j]["name"] for j in joints]


# ---- Tests ----

@pytest.fixture(scope="module")
def dance():
    return danceformer.generate(SONG, seed=1)


def test_installed_under_the_prefix():
    if not PREFIX.parts:
        pytest.skip("DANCEFORMER_TEST_PREFIX is unset")
    assert Path(danceformer.__file__).resolve().is_relative_to(PREFIX.resolve())
    assert danceformer.default_model_path() == (PREFIX / "share" / "danceformer" / "danceformer-default.dfm").resolve()


def test_the_dance_is_the_commands_within_1mm(dance, tmp_path):
    r = run_cli("generate", SONG, "--seed", 1, "-o", tmp_path / "cli.glb")
    assert r.returncode == 0, r.stderr
    times, cli_xyz, names = glb_joint_positions(tmp_path / "cli.glb")
    assert names == list(danceformer.joint_names)
    xyz = dance.joint_positions(fps=60)
    assert xyz.shape == (len(times), 24, 3) and xyz.dtype == np.float64
    assert np.allclose(times, np.arange(len(times)) / 60, atol=1e-4)
    assert np.abs(xyz - cli_xyz).max() < 1e-3
    # save() writes the command's file.
    dance.save(tmp_path / "api.glb")
    assert (tmp_path / "api.glb").read_bytes() == (tmp_path / "cli.glb").read_bytes()


def test_what_it_reports(dance, tmp_path):
    assert dance.duration == pytest.approx(dance.song_duration - 1e-3)
    assert 29.5 < dance.song_duration < 30.5
    beats = dance.beat_times
    assert isinstance(beats, np.ndarray) and len(beats) > 40 and np.all(np.diff(beats) > 0)
    assert dance.key_times[0] == 0 and dance.key_times[-1] == pytest.approx(dance.duration)
    assert dance.fps == 60 and 145 < dance.tempo < 158
    xyz = dance.joint_positions(fps=30)
    assert xyz.shape == (int(np.floor(dance.duration * 30)) + 1, 24, 3)
    # metres, y up: in the median frame the lowest joint at the floor, the head 1-1.9 m above it.
    head = danceformer.joint_names.index("Head")
    low = xyz[:, :, 1].min(axis=1)
    assert abs(np.median(low)) < 0.05
    assert 1.0 < np.median(xyz[:, head, 1] - low) < 1.9
    assert np.allclose(dance.joint_positions_at(1.0), dance.joint_positions(fps=60)[60])
    for ext in ("gltf", "bvh", "fbx", "json"):
        dance.save(str(tmp_path / f"d.{ext}"))
        assert (tmp_path / f"d.{ext}").stat().st_size > 1000
    dance.save(tmp_path / "m.glb", rig="mixamo")
    assert b"mixamorig:Hips" in (tmp_path / "m.glb").read_bytes()
    assert "key poses" in repr(dance)


def test_options(tmp_path):
    d = danceformer.generate(str(SONG), seed=7, fps=30, cleanup=False)
    d.save(tmp_path / "api.bvh")
    r = run_cli("generate", SONG, "--seed", 7, "--fps", 30, "--no-cleanup", "-o", tmp_path / "cli.bvh")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "api.bvh").read_bytes() == (tmp_path / "cli.bvh").read_bytes()
    g = danceformer.generate(SONG, beat_times=[1, 2, 3, 4, 5, 6], max_key_bpm=0)
    assert list(g.beat_times) == [1, 2, 3, 4, 5, 6] and g.tempo == 0
    # --energy: the same dance as the command; more beat-to-beat motion than at 1.
    e = danceformer.generate(SONG, seed=1, energy=1.6)
    e.save(tmp_path / "api_e.bvh")
    r = run_cli("generate", SONG, "--seed", 1, "--energy", 1.6, "-o", tmp_path / "cli_e.bvh")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "api_e.bvh").read_bytes() == (tmp_path / "cli_e.bvh").read_bytes()
    one = danceformer.generate(SONG, seed=1)

    def beat_motion(d):
        p = d.joint_positions(fps=60)
        p = p - p[:, :1]  # pelvis-relative
        return np.linalg.norm(np.diff(p[::30], axis=0), axis=2).mean()

    assert beat_motion(e) > 1.2 * beat_motion(one)
    # --pulse: the same dance as the command, another than the model's own.
    p = danceformer.generate(SONG, seed=1, pulse=0.5)
    p.save(tmp_path / "api_p.bvh")
    r = run_cli("generate", SONG, "--seed", 1, "--pulse", 0.5, "-o", tmp_path / "cli_p.bvh")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "api_p.bvh").read_bytes() == (tmp_path / "cli_p.bvh").read_bytes()
    assert not np.array_equal(p.joint_positions(fps=60), one.joint_positions(fps=60))


def test_an_unedited_key_pose_file_gives_the_same_dance(dance, tmp_path):
    dance.save(tmp_path / "d.json")
    again = danceformer.generate(SONG, seed=1, keyposes=tmp_path / "d.json")
    assert np.array_equal(again.joint_positions(fps=60), dance.joint_positions(fps=60))


def test_bad_input_raises_the_commands_errors(dance, tmp_path):
    missing = tmp_path / "missing.mp3"
    with pytest.raises(danceformer.InputError) as e:
        danceformer.generate(missing)
    assert isinstance(e.value, danceformer.Error) and isinstance(e.value, RuntimeError)
    assert e.value.exit_code == 2
    r = run_cli("generate", missing, "-o", tmp_path / "x.glb")
    assert r.returncode == 2 and r.stderr.strip().splitlines()[-1] == "error: " + str(e.value)

    (tmp_path / "bad.dfm").write_bytes(b"DFMODEL not a model at all")
    with pytest.raises(danceformer.ModelError) as e:
        danceformer.generate(SONG, model_path=tmp_path / "bad.dfm")
    r = run_cli("generate", SONG, "--model", tmp_path / "bad.dfm", "-o", tmp_path / "x.glb")
    assert r.returncode == 3 and r.stderr.strip().splitlines()[-1] == "error: " + str(e.value)

    with pytest.raises(ValueError, match=r"^--fps must be in \(0, 1000\], got 0$") as e:
        danceformer.generate(SONG, fps=0)
    assert isinstance(e.value, danceformer.UsageError) and e.value.exit_code == 1
    with pytest.raises(danceformer.UsageError, match=r"^--energy must be in \[0.25, 4\], got 0$"):
        danceformer.generate(SONG, energy=0)
    with pytest.raises(danceformer.UsageError, match=r"^--pulse must be in \[0, 0.9\], got 0.95$"):
        danceformer.generate(SONG, pulse=0.95)
    (tmp_path / "k.json").write_text("{}")
    with pytest.raises(danceformer.UsageError, match="--keyposes keeps the file's"):
        danceformer.generate(SONG, energy=2, keyposes=tmp_path / "k.json")
    (tmp_path / "k.json").unlink()
    with pytest.raises(danceformer.UsageError, match="--bpm and --beats exclude each other"):
        danceformer.generate(SONG, bpm=120, beat_times=[1, 2, 3])
    with pytest.raises(danceformer.UsageError, match="unknown extension"):
        dance.save(tmp_path / "x.mp3")
    with pytest.raises(danceformer.UsageError):
        dance.save(tmp_path / "x.glb", rig="blender")
    with pytest.raises(danceformer.OutputError):
        dance.save(tmp_path / "no" / "such" / "x.glb")
    with pytest.raises(ValueError):
        dance.joint_positions(fps=0)
    with pytest.raises(TypeError):
        danceformer.generate(SONG, seed="one")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.dfm"]
