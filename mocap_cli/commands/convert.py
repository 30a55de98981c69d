"""``mocap convert``: one file to another format."""

from __future__ import annotations

from pathlib import Path

import click

import formats
from mocap_cli.commands.common import (check_output, force_option, input_options, load_map, map_option, read,
                                       source_argument, write)

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]


def to_performer_for_anim(target: Path, motion, user_map: dict | None = None):
    """``.anim`` holds the thesis performer only: retarget anything else onto it
    (``user_map``: source joint -> performer joint names, as ``--map`` gives)."""
    from formats import skeletons
    from mocap_cli.steps import Retarget

    if formats.lookup(target).name != "anim" or skeletons.is_performer(motion.skeleton) or not motion.frames:
        return motion  # (the writer refuses a take of no frames)
    out = Retarget(skeletons.performer(), user_map)(motion)
    info = out.meta["retarget"]
    click.echo(f"retargeted onto the thesis performer for .anim: {info['mapped']} of "
               f"{info['source_joints']} joints mapped", err=True)
    return out


@click.command(short_help="Convert between .anim, BVH, USD, FBX and glTF.")
@source_argument
@click.argument("positional_target", metavar="[TARGET]", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", "target", type=click.Path(dir_okay=False, path_type=Path),
              help="Output file (or give it as the second argument).")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), help="Resample to this frame rate.")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True),
              help="Metres per unit of a BVH input (default: detected from the skeleton's size).")
@click.option("--rest-frame", type=click.IntRange(min=0),
              help="Frame of an .anim input that shows the T-pose (files of the original prototype).")
@click.option("--rotation-order", type=click.Choice(ORDERS, case_sensitive=False),
              help="Euler order of a BVH output (default: the source's per-joint orders, else ZXY).")
@click.option("--out-units", metavar="UNIT",
              help="Unit of a BVH output: m, dm, cm, mm, in, cmu or metres per unit (default: cm for a human rig).")
@click.option("--no-mesh", is_flag=True, help="Leave the mannequin mesh out of a glTF/GLB output (the skin and animation only).")
@click.option("--usd-double", is_flag=True,
              help="Also store double-precision copies in a USD output, so USD -> USD is bit-exact "
                   "(about three times the size; other tools read the standard float samples).")
@click.option("--name", metavar="NAME",
              help="The take's name in an FBX output (its animation stack) or a glTF one (its animation); "
                   "default: the source's take, else its file name.")
@map_option
@input_options
@force_option
def command(source, positional_target, target, fps, scale, rest_frame, rotation_order, out_units, no_mesh, usd_double,
            name, map_file, force, reading):
    """Convert SOURCE to TARGET (-o TARGET, as every command writes, or the second
    argument); formats from the extensions (.anim, .bvh, .usda, .usdc, .usd, .fbx,
    .glb, .gltf).

    A skeleton other than the thesis performer is retargeted onto it when
    TARGET is .anim. The output is written atomically: an interrupted
    conversion leaves any previous TARGET as it was. SOURCE is never written.

    \b
    Examples:
      mocap convert walk.bvh -o walk.usdc
      mocap convert walk.bvh walk.usdc
      mocap convert take.usdc copy.usdc --usd-double
      mocap convert take.bvh take.glb
      mocap convert take.usda take.fbx
      mocap convert mixamo.fbx take.bvh
      mocap convert library.fbx run.bvh --take Run_Fast
      mocap convert take.anim take.bvh --fps 60
      mocap convert cmu_01_01.bvh take.anim
      mocap convert old_take.anim take.usda --rest-frame 0
    """
    from mocap_cli.steps import Resample

    if (target is None) == (positional_target is None):
        raise click.UsageError("give the output once: -o TARGET (or TARGET after SOURCE)")
    target = target or positional_target
    check_output(source, target, force)
    motion = read(source, scale=scale, rest_frame=rest_frame, **reading)
    if fps:
        motion = Resample(fps)(motion)
    motion = to_performer_for_anim(target, motion, load_map(map_file))
    if name:
        motion.meta["name"] = name
    options = {"rotation_order": rotation_order.upper()} if rotation_order else {}
    if usd_double:
        options["precise"] = True
    if no_mesh:
        options["mesh"] = False
    if out_units:
        from formats.units import parse_units

        try:
            options["units"] = parse_units(out_units)
        except ValueError as e:
            raise click.BadParameter(str(e), param_hint="--out-units") from None
    write(target, motion, force, **options)
