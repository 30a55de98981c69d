"""FBX and glTF exchange: mocap's writers and readers side by side with Blender's.

On CMU 01_01 (2,752 frames, 38 joints):

1. mocap writes ``.fbx`` and ``.glb`` and reads each back (best of ``--repeat``;
   goals: a write under 1 s, a read under 0.5 s on the 2-core machine);
2. with ``--blender PYTHON`` (a Python that has ``bpy``, Blender 5 from PyPI),
   Blender imports the same BVH once and times its own FBX and glTF exporters
   on it in the same run; the ratios mocap / Blender are printed;
3. Blender then imports mocap's ``.fbx`` and ``.glb`` and reports its bones and
   frame range: every joint must be a bone and every frame keyed.

Run: ``python bench/exchange.py [--repeat 3] [--blender /path/to/python-with-bpy]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from timing import best  # noqa: E402  (bench/timing.py)

CMU = ROOT / "tests" / "data" / "bvh" / "assimp_01_01.bvh"

BLENDER = r"""
import bpy, json, sys, time
src, out, repeat = sys.argv[-3], sys.argv[-2], int(sys.argv[-1])
result = {"version": bpy.app.version_string}
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=src, global_scale=0.0254 / 0.45, update_scene_fps=True, update_scene_duration=True)
arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
arm.select_set(True)
bpy.context.view_layer.objects.active = arm
for name, export in (("fbx", lambda p: bpy.ops.export_scene.fbx(filepath=p, bake_anim=True,
                                                                  bake_anim_simplify_factor=0.0)),
                     ("glb", lambda p: bpy.ops.export_scene.gltf(filepath=p, export_format="GLB",
                                                                   export_animations=True))):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        export(out + "/blender." + name)
        best = min(best, time.perf_counter() - t)
    result["write_" + name] = best
for name in ("fbx", "glb"):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    t = time.perf_counter()
    if name == "fbx":
        bpy.ops.import_scene.fbx(filepath=out + "/mocap.fbx")
    else:
        bpy.ops.import_scene.gltf(filepath=out + "/mocap.glb")
    result["import_" + name] = time.perf_counter() - t
    arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    action = arms[0].animation_data.action if arms and arms[0].animation_data else None
    result["bones_" + name] = len(arms[0].data.bones) if arms else 0
    curves = [fc for layer in action.layers for strip in layer.strips for bag in strip.channelbags
              for fc in bag.fcurves] if action else []
    result["keys_" + name] = max((len(fc.keyframe_points) for fc in curves), default=0)
    result["frames_" + name] = list(action.frame_range) if action else None
print("RESULT " + json.dumps(result))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--blender", metavar="PYTHON", help="a Python interpreter with bpy (Blender 5) for the peers")
    args = ap.parse_args()
    motion = formats.read(CMU)
    print(f"CMU 01_01: {motion.frames} frames, {len(motion.skeleton)} joints")
    ours = {}
    with tempfile.TemporaryDirectory() as d:
        for ext in ("fbx", "glb"):
            path = Path(d) / f"mocap.{ext}"
            ours["write_" + ext] = best(lambda: formats.write(path, motion), args.repeat)
            ours["read_" + ext] = best(lambda: formats.read(path), args.repeat)
            print(f"mocap {ext}: write {ours['write_' + ext]:.3f} s (goal < 1 s), read {ours['read_' + ext]:.3f} s "
                  f"(goal < 0.5 s), {path.stat().st_size / 1e6:.2f} MB")
        if not args.blender:
            print("Blender peers skipped (no --blender PYTHON given)")
            return
        script = Path(d) / "blender_peer.py"
        script.write_text(BLENDER)
        run = subprocess.run([args.blender, str(script), str(CMU), d, str(args.repeat)], capture_output=True,
                             text=True)
        line = next((x for x in run.stdout.splitlines() if x.startswith("RESULT ")), None)
        if line is None:
            print("Blender failed:\n" + run.stdout[-2000:] + run.stderr[-2000:])
            sys.exit(1)
        theirs = json.loads(line[len("RESULT "):])
    print(f"Blender {theirs['version']}, same run:")
    for ext in ("fbx", "glb"):
        ratio = ours["write_" + ext] / theirs["write_" + ext]
        print(f"  {ext} export: Blender {theirs['write_' + ext]:.3f} s; mocap / Blender = {ratio:.2f}")
    for ext in ("fbx", "glb"):
        frames = theirs["frames_" + ext]
        ok = theirs["bones_" + ext] == len(motion.skeleton) and theirs["keys_" + ext] == motion.frames
        print(f"  Blender imports mocap's {ext}: {theirs['bones_' + ext]} bones of {len(motion.skeleton)} joints, "
              f"{theirs['keys_' + ext]} keys per curve of {motion.frames} frames, action frames {frames} "
              f"({'every joint and frame' if ok else 'MISSING joints or frames'}), "
              f"import {theirs['import_' + ext]:.2f} s")


if __name__ == "__main__":
    main()
