"""``mocap retarget``: transfer a take onto another skeleton."""

from __future__ import annotations

import click

from mocap_cli.commands.common import (check_output, force_option, input_options, load_map, map_option, output_option,
                                       read, source_argument, write)
from mocap_cli.terminal import printable

SHOWN = 12  # names listed before "and N more"


def mapping_lines(pairs: dict, target_names) -> str:
    """``  joints: LeftArm <- LeftArm, ...`` and ``  not mapped: ...``: which target joints took
    which source joint's motion, and which stayed at rest."""
    def listed(items):
        return ", ".join(items[:SHOWN]) + (f" and {len(items) - SHOWN} more" if len(items) > SHOWN else "")

    lines = [f"  joints (target <- source): {listed([f'{t} <- {s}' for t, s in pairs.items()])}"]
    rest = [n for n in target_names if n not in pairs]
    if rest:
        lines.append(f"  not mapped (kept at rest): {listed(rest)}")
    return "\n".join(lines)


@click.command(short_help="Transfer a take onto another skeleton.")
@source_argument
@click.option("--to", "to", required=True,
              help="Target skeleton: performer, kinect_v2, or a .bvh, .usd(a/c), .fbx, .gltf or .glb file.")
@output_option
@map_option
@input_options
@force_option
def command(source, to, target, map_file, force, reading):
    """Retarget SOURCE onto the skeleton given by --to, through a shared T-pose
    (a rest that is not a T-pose is corrected); the root path is scaled by the
    ratio of leg lengths, unmapped target joints stay at rest.

    \b
    Examples:
      mocap retarget cmu_01_01.bvh --to performer -o take.anim
      mocap retarget take.anim --to character.glb -o character_take.usdc
      mocap retarget cmu_01_01.bvh --to mixamo_character.fbx -o mixamo_take.fbx
      mocap retarget take.bvh --to rig.bvh -o rig_take.bvh --map names.json
    """
    from mocap_cli.steps import Retarget
    from mocap_cli.targets import load_target

    check_output(source, target, force)
    target_skeleton, meta = load_target(to, bool(reading["allow_outside"]))
    out = Retarget(target_skeleton, load_map(map_file), meta)(read(source, **reading))
    info = out.meta["retarget"]
    rest = "a T-pose" if info["source_tpose"] else f"corrected to a T-pose ({info['source_rest_deviation_deg']:.0f}° off)"
    click.echo(f"mapped {info['mapped']} of {info['target_joints']} target joints; source rest {rest}; "
               f"root scaled by {info['hip_ratio']:.3f} ({info['root_scaled_by']})", err=True)
    click.echo(printable(mapping_lines(info["pairs"], target_skeleton.names)), err=True)
    write(target, out, force)
