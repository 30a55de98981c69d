"""ufbx as an independent oracle, run in a child process (ufbx 0.0.x crashes when an
evaluated scene is freed while in use, and at interpreter exit): prints, as JSON, every
node's world position at the given times of a take (evaluated by ufbx), with the scene's
unit and axes.

    python tests/ufbx_oracle.py FILE '[t0, t1, ...]' [TAKE]
"""

import json
import os
import sys

import ufbx


def main():
    path, times = sys.argv[1], json.loads(sys.argv[2])
    take = sys.argv[3] if len(sys.argv) > 3 else None
    scene = ufbx.load_file(path)
    stacks = list(scene.anim_stacks)
    stack = next((s for s in stacks if s.name == take), None) if take else (stacks[0] if stacks else None)
    axes = scene.settings.axes
    out = {"unit_meters": scene.settings.unit_meters, "fps": scene.settings.frames_per_second,
           "axes": [int(axes.right.value), int(axes.up.value), int(axes.front.value)],
           "names": [n.name for n in scene.nodes], "takes": [s.name for s in stacks], "frames": []}
    for t in times:
        ev = scene.evaluate(stack.anim, t) if stack else scene
        out["frames"].append([[n.node_to_world.c3.x, n.node_to_world.c3.y, n.node_to_world.c3.z] for n in ev.nodes])
    print(json.dumps(out))
    sys.stdout.flush()
    os._exit(0)  # skip ufbx's teardown


if __name__ == "__main__":
    main()
