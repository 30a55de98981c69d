"""``mocap retarget``: transfer a take onto another skeleton."""

from __future__ import annotations

import json
from pathlib import Path

import click

from mocap_cli.commands.common import (UserError, check_output, force_option, input_options, output_option, read,
                                       source_argument, write)


def load_map(path: Path | None) -> dict | None:
    """A user's joint map: a JSON object of source joint -> target joint names."""
    if path is None:
        return None
    try:
        user_map = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise UserError(f"{path}:{e.lineno}: expected a JSON object of joint names ({e.msg})") from None
    if not isinstance(user_map, dict) or not all(isinstance(v, str) for v in user_map.values()):
        raise UserError(f"{path}: expected a JSON object of source joint -> target joint names")
    return user_map


@click.command(short_help="Transfer a take onto another skeleton.")
@source_argument
@click.option("--to", "to", required=True,
              help="Target skeleton: performer, kinect_v2, or a .bvh, .usd(a/c), .fbx, .gltf or .glb file.")
@output_option
@click.option("--map", "map_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help='JSON object of source joint -> target joint names, adding to the automatic matching.')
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
               f"root scaled by {info['hip_ratio']:.3f}", err=True)
    write(target, out, force)
