"""``mocap retarget``: transfer a take onto another skeleton."""

from __future__ import annotations

import click

from mocap_cli.commands.common import (check_output, force_option, input_options, load_map, map_option, map_out_option,
                                       output_option, read, save_map, source_argument, write)
from mocap_cli.terminal import printable

SHOWN = 12  # names listed before "and N more"


def mapping_lines(pairs: dict, target_names, face=()) -> str:
    """``  joints: LeftArm <- LeftArm, ...`` and ``  not mapped: ...``: which target joints took
    which source joint's motion, and every one that stayed at rest (the target's ``face``
    landmarks counted, not named)."""
    def listed(items):
        return ", ".join(items[:SHOWN]) + (f" and {len(items) - SHOWN} more" if len(items) > SHOWN else "")

    lines = [f"  joints (target <- source): {listed([f'{t} <- {s}' for t, s in pairs.items()])}"]
    rest = [n for n in target_names if n not in pairs and n not in face]
    landmarks = [n for n in face if n not in pairs]
    if landmarks:
        rest.append(f"the {len(landmarks)} face landmarks")
    if rest:  # every one named: these are what a user may want to map by hand
        lines.append(f"  not mapped (kept at rest): {', '.join(rest)}")
    return "\n".join(lines)


def confidence_line(confidence: dict) -> str:
    """``  confidence: 20 pairs sure, 4 likely, 2 guessed: a, b``: how each pair was found."""
    sure = [t for t, c in confidence.items() if c >= 0.9]
    likely = [t for t, c in confidence.items() if 0.6 <= c < 0.9]
    guessed = [t for t, c in confidence.items() if c < 0.6]
    line = f"  confidence: {len(sure)} pairs sure (0.9 or more), {len(likely)} likely (0.6 to 0.9), {len(guessed)} guessed"
    return line + (f": {', '.join(guessed[:SHOWN])}" if guessed else "")


@click.command(short_help="Transfer a take onto another skeleton.")
@source_argument
@click.option("--to", "to", required=True, metavar="SKELETON",
              help="Target skeleton: a built-in one (performer, kinect_v2, mixamo, unity, vrm, ue5, smpl) or a .bvh, "
                   ".usd(a/c), .fbx, .gltf or .glb file.")
@output_option
@map_option
@map_out_option
@click.option("--report", is_flag=True,
              help="Print how the result follows the source: each limb's direction, the hands', feet's and head's "
                   "places in leg lengths, and how far standing feet slide.")
@input_options
@force_option
def command(source, to, target, map_file, map_out, report, force, reading):
    """Retarget SOURCE onto the skeleton given by --to, through a shared T-pose
    (a rest that is not a T-pose is corrected); the root path is scaled by the
    ratio of leg lengths, unmapped target joints stay at rest.

    Joints are matched by each rig's shape (spine, arms, legs and fingers from
    the hierarchy and the rest pose; left and right from where the toes
    point), their names a weak prior, so rigs of any names map. A rig that is
    not a humanoid is refused unless --map pairs its joints. --map-out writes
    the map used; give it back with --map to get the same result for every
    take of the same rigs.

    \b
    Examples:
      mocap retarget cmu_01_01.bvh --to performer -o take.anim
      mocap retarget take.anim --to character.glb -o character_take.usdc
      mocap retarget cmu_01_01.bvh --to mixamo -o mixamo_take.fbx --report
      mocap retarget take.bvh --to rig.glb -o rig_take.glb --map-out rig_map.json
      mocap retarget take2.bvh --to rig.glb -o rig_take2.glb --map rig_map.json
    """
    from mocap_cli.report import render_retarget, retarget_report
    from mocap_cli.steps import Retarget
    from mocap_cli.targets import load_target

    check_output(source, target, force)
    if map_out is not None:
        if map_out.resolve() in (source.resolve(), target.resolve()):
            raise click.BadParameter("the map must not replace the source or the output", param_hint="--map-out")
        check_output(source, map_out, force, known_format=False)
    target_skeleton, meta = load_target(to, bool(reading["allow_outside"]))
    motion = read(source, **reading)
    out = Retarget(target_skeleton, load_map(map_file), meta)(motion)
    info = out.meta["retarget"]
    rest = "a T-pose" if info["source_tpose"] else f"corrected to a T-pose ({info['source_rest_deviation_deg']:.0f}° off)"
    click.echo(f"mapped {info['mapped']} of {info['target_joints']} target joints; source rest {rest}; "
               f"root scaled by {info['hip_ratio']:.3f} ({info['root_scaled_by']})", err=True)
    face = [target_skeleton.names[j] for j in out.groups.get("face", ())]
    click.echo(printable(mapping_lines(info["pairs"], target_skeleton.names, face)), err=True)
    click.echo(printable(confidence_line(info["confidence"])), err=True)
    if report:
        click.echo(printable(render_retarget(retarget_report(motion, out))), err=True)
    write(target, out, force)
    if map_out is not None:
        save_map(map_out, info, source, to, force)
        click.echo(printable(f"wrote {map_out}: the joint map ({len(info['pairs'])} pairs)"), err=True)
