"""Imports danceformer's .glb / .gltf / .bvh / .fbx files in Blender (headless) and compares the
imported armature's joint world positions with the expected ones.

Usage:
  blender -b --factory-startup --python tools/blender/check_import.py -- \
      --expected EXPECTED.json FILE.glb FILE.bvh ...

EXPECTED.json (written by the tests from danceformer's own forward kinematics):
  {"fps": 30, "frames": [0, 7, ...], "joints": ["Pelvis", ...],
   "positions_m": [[[x, y, z] x joints] x frames],   # y up, metres (glTF / SMPL frame)
   "num_frames": T}                                   # optional: the dance's frame count
FBX files are imported with Blender's own FBX importer, which takes the frame rate from the
file: the scene is set to 25 fps before, and the check fails unless the import set it to "fps".
For FBX files the armature must also have exactly the expected bones and, with "num_frames",
the action's frame range must be [1, num_frames]. With "parents" (the SMPL parent of each joint)
and a mesh in the .fbx, the skinned proxy figure is checked too: its first 23 boxes (24
vertices each, the bone from joint j's parent to joint j for j = 1..23, io/proxy_mesh.h) must
have their centres, as Blender deforms them, at the midpoints of the expected joint positions.
Blender is z up: its importers map (x, y, z) -> (x, -z, y). The joint position is the pose
bone's head. BVH files are in centimetres (global_scale 0.01). Prints one summary line per file
("blender-check FILE: max error X mm over N joints x M frames") and exits 1 when any error
exceeds --tol-mm (default 1) or a joint is missing, 2 on a usage problem.
"""
import builtins
import contextlib
import json
import os
import sys

import bpy
from mathutils import Vector

# Debian 12's Blender 3.4 glTF importer calls np.bool, which numpy 1.24 (Debian's python3-numpy)
# removed ("module 'numpy' has no attribute 'bool'"); restore the alias it meant (the builtin).
import numpy as _np
if "bool" not in _np.__dict__:
    _np.bool = bool


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    expected, tol_mm, files = None, 1.0, []
    i = 0
    while i < len(argv):
        if argv[i] == "--expected":
            expected = argv[i + 1]
            i += 2
        elif argv[i] == "--tol-mm":
            tol_mm = float(argv[i + 1])
            i += 2
        else:
            files.append(argv[i])
            i += 1
    if not expected or not files:
        print("usage: ... -- --expected EXPECTED.json FILE ...", file=sys.stderr)
        sys.exit(2)
    return expected, tol_mm, files


@contextlib.contextmanager
def _open_without_universal_newlines():
    """Debian 12's Blender 3.4 BVH importer opens the file with mode 'rU', which Python 3.11
    (the system Python that Debian's Blender runs) rejects ("invalid mode: 'rU'"); 'r' is the
    same thing in Python 3, so drop the 'U' while the importer runs."""
    real_open = builtins.open

    def patched(file, mode="r", *args, **kwargs):
        return real_open(file, mode.replace("U", ""), *args, **kwargs)

    builtins.open = patched
    try:
        yield
    finally:
        builtins.open = real_open


def import_file(path, fps):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = int(round(fps))
    scene.render.fps_base = 1.0
    ext = os.path.splitext(path)[1].lower()
    if ext in (".glb", ".gltf"):
        bpy.ops.import_scene.gltf(filepath=path)
    elif ext == ".bvh":
        with _open_without_universal_newlines():
            bpy.ops.import_anim.bvh(filepath=path, global_scale=0.01, axis_forward="-Z", axis_up="Y",
                                    rotate_mode="NATIVE", use_fps_scale=False,
                                    update_scene_fps=False, update_scene_duration=True,
                                    frame_start=1)
    elif ext == ".fbx":
        scene.render.fps = 25  # the importer must set the file's rate
        bpy.ops.import_scene.fbx(filepath=path)
    else:
        raise SystemExit(f"blender-check {path}: unknown extension")
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    if len(arms) != 1:
        raise SystemExit(f"blender-check {path}: expected one armature, found {len(arms)}")
    return scene, arms[0]


def main():
    expected_path, tol_mm, files = parse_args()
    with open(expected_path) as f:
        exp = json.load(f)
    failed = False
    for path in files:
        scene, arm = import_file(path, exp["fps"])
        action = arm.animation_data.action if arm.animation_data else None
        if action is None:
            print(f"blender-check {path}: the armature has no animation")
            failed = True
            continue
        first = action.frame_range[0]
        worst, worst_at = 0.0, ""
        missing = [n for n in exp["joints"] if n not in arm.pose.bones]
        if missing:
            print(f"blender-check {path}: bones missing: {missing}")
            failed = True
            continue
        for fi, frame in enumerate(exp["frames"]):
            scene.frame_set(int(round(first + frame)))
            for ji, name in enumerate(exp["joints"]):
                head = arm.matrix_world @ arm.pose.bones[name].head
                x, y, z = exp["positions_m"][fi][ji]
                want = Vector((x, -z, y))
                err = (head - want).length * 1000.0
                if err > worst:
                    worst, worst_at = err, f"{name} at frame {frame}"
        n_j, n_f = len(exp["joints"]), len(exp["frames"])
        ok = worst <= tol_mm
        meshes = [o for o in scene.objects if o.type == "MESH"]
        if path.lower().endswith(".fbx") and meshes and "parents" in exp:
            mesh_worst, mesh_at = 0.0, ""
            for fi, frame in enumerate(exp["frames"]):
                scene.frame_set(int(round(first + frame)))
                ev = meshes[0].evaluated_get(bpy.context.evaluated_depsgraph_get())
                verts = [ev.matrix_world @ v.co for v in ev.data.vertices]
                for j in range(1, n_j):
                    c = sum(verts[24 * (j - 1):24 * j], Vector()) / 24.0
                    a, b = exp["positions_m"][fi][exp["parents"][j]], exp["positions_m"][fi][j]
                    want = Vector(((a[0] + b[0]) / 2, -(a[2] + b[2]) / 2, (a[1] + b[1]) / 2))
                    err = (c - want).length * 1000.0
                    if err > mesh_worst:
                        mesh_worst, mesh_at = err, f"bone {exp['joints'][j]} at frame {frame}"
            print(f"blender-check {path}: mesh {len(meshes[0].data.vertices)} vertices, "
                  f"{len(meshes[0].vertex_groups)} vertex groups, deformed bone-box centres max error "
                  f"{mesh_worst:.4f} mm ({mesh_at})")
            ok &= mesh_worst <= tol_mm
        if path.lower().endswith(".fbx"):
            fps = scene.render.fps / scene.render.fps_base
            bones = sorted(b.name for b in arm.data.bones)
            last = action.frame_range[1]
            print(f"blender-check {path}: scene fps {fps:g}, {len(bones)} bones, action frames "
                  f"{first:g}..{last:g}")
            if abs(fps - exp["fps"]) > 1e-6:
                print(f"blender-check {path}: scene fps {fps:g}, expected {exp['fps']:g}")
                ok = False
            if bones != sorted(exp["joints"]):
                print(f"blender-check {path}: bones {bones}, expected {sorted(exp['joints'])}")
                ok = False
            if "num_frames" in exp and (first != 1 or last != exp["num_frames"]):
                print(f"blender-check {path}: action frames {first:g}..{last:g}, expected 1..{exp['num_frames']}")
                ok = False
        failed |= not ok
        print(f"blender-check {path}: max error {worst:.4f} mm ({worst_at}) over {n_j} joints x "
              f"{n_f} frames (first key at Blender frame {first:g}): {'OK' if ok else 'FAIL'}")
    sys.exit(1 if failed else 0)


main()
