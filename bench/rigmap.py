"""Retargeting rigs of meaningless names: how well the shape maps them, and what it costs.

Each source take and target rig of our real corpus gets its joints renamed j000... in a
shuffled order; the take is retargeted onto the renamed rig (joints mapped by shape alone)
and each arm and leg bone of the result is compared with the source's (median over frames
of the angle between their world directions; the limbs found by the original names). The
goal: every limb within 5 degrees. Then the time of one retarget with the shape map
against, in the same run, the same retarget by names (the original rigs) and the forward
kinematics of the take (the floor of any retarget).

Run: ``python bench/rigmap.py [--seconds 10] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import formats  # noqa: E402
from mocap_cli.retarget import canonical_names, retarget  # noqa: E402
from mocap_cli.targets import load_target  # noqa: E402
from timing import interleaved  # noqa: E402  (bench/timing.py)

DATA = ROOT / "tests" / "data"
SOURCES = ["bvh/assimp_01_01.bvh", "bvh/bandai_dataset-1_walk_normal_001.bvh", "fbx/mixamo_punching_left.fbx",
           "bvh/mocapnet_makehuman_default.bvh", "bvh/pymo_AV_8Walk.bvh"]
TARGETS = ["fbx/mixamo_punching_left.fbx", "bvh/assimp_01_01.bvh", "gltf/khronos_cesiumman_skeleton.gltf",
           "bvh/mocapnet_daz_friendly_cmu.bvh", "usd/pixar_testUsdImagingGLSkeleton_skeleton.usda", "kinect_v2",
           "mixamo", "unity", "ue5", "smpl"]
LIMBS = [(f"{a}{s}", f"{b}{s}") for s in ("Left", "Right")
         for a, b in (("Shoulder", "Elbow"), ("Elbow", "Wrist"), ("Hip", "Knee"), ("Knee", "Ankle"))]


def meaningless(skeleton):
    ids = np.random.default_rng(len(skeleton)).permutation(len(skeleton))
    return skeleton.replace(names=tuple(f"j{i:03d}" for i in ids))


def worst_limb(source, out, target_roles: dict) -> float:
    src = {c: j for j, c in canonical_names(source.skeleton)[1].items()}
    _, p0 = source.world()
    _, p1 = out.world()
    worst = 0.0
    for a, b in LIMBS:
        d0, d1 = p0[:, src[b]] - p0[:, src[a]], p1[:, target_roles[b]] - p1[:, target_roles[a]]
        cos = np.sum(d0 * d1, -1) / np.linalg.norm(d0, axis=-1) / np.linalg.norm(d1, axis=-1)
        worst = max(worst, float(np.median(np.degrees(np.arccos(np.clip(cos, -1, 1))))))
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="take length used from each source")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    print(f"{'source':34} {'target':34} {'worst limb':>10} {'shape s':>8} {'names s':>8} {'FK s':>6} "
          f"{'shape/names':>11}")
    worst_all = 0.0
    for s in SOURCES:
        take = formats.read(DATA / s).slice(0, args.seconds)
        blind_take = take.replace(skeleton=meaningless(take.skeleton))
        for t in TARGETS:
            if t == s:
                continue
            sk, meta = load_target(t if "/" not in t else str(DATA / t))
            blind = meaningless(sk)
            named = retarget(take, sk, target_meta=meta)
            roles = {role: sk.index(name) for name, role in named.meta["retarget"]["roles"].items()}
            worst = worst_limb(take, retarget(blind_take, blind, target_meta=meta), roles)
            worst_all = max(worst_all, worst)
            times = interleaved({"shape": lambda: retarget(blind_take, blind, target_meta=meta),
                                 "names": lambda: retarget(take, sk, target_meta=meta), "fk": take.world}, args.repeat)
            print(f"{s.split('/')[-1][:34]:34} {t.split('/')[-1][:34]:34} {worst:9.2f}° {times['shape']:8.3f} "
                  f"{times['names']:8.3f} {times['fk']:6.3f} {times['shape'] / times['names']:11.2f}")
    print(f"worst limb over every pair: {worst_all:.2f}° (goal: <= 5°)")


if __name__ == "__main__":
    main()
