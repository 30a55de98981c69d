"""``mocap info``: what a file or a raw take holds."""

from __future__ import annotations

import json
from pathlib import Path

import click

from mocap_cli.commands.common import input_options, read
from mocap_cli.terminal import printable


def take_facts(path: Path, allow_outside: bool = False) -> tuple[dict, list[str]]:
    """A take's facts (``rawtake.describe_take``) with each 64-byte glove stream's
    gesture counts, and those as text lines."""
    from formats import rawtake
    from mocap_cli.solve.glove import GLOVE_KINDS, stream_gestures

    take = rawtake.read_take(path, allow_outside)
    facts = rawtake.describe_take(take)
    lines = []
    for name, stream in take.streams.items():
        if stream.kind in GLOVE_KINDS and stream.payloads and (stream.kind != "glove5dt" or
                                                                stream.layout.get("report") == 64):
            g = stream_gestures(stream)
            facts["streams"][name]["gestures"] = g
            lines.append(f"{name} gestures (SDK numbers, -1 none): " + ", ".join(f"{k}: {v}" for k, v in sorted(g.items())))
    return facts, lines


@click.command(short_help="Describe an animation file or a raw take.")
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of text.")
@click.option("--scale", type=click.FloatRange(min=0, min_open=True), help="Metres per unit of a BVH file.")
@input_options
def command(path, as_json, scale, reading):
    """Describe an animation file: format, joints, frames, duration, frame rate,
    units, groups with their tracked fraction, and any warnings; a raw take
    directory: each stream's samples, measured rate, gaps, drops and errors; or a
    Kinect body recording (NTU RGB+D, KinectReader, Kinectron): its frames and people.

    \b
    Examples:
      mocap info take.bvh
      mocap info take.usda --json
      mocap info take01/
      mocap info S001C001P001R001A001.skeleton
    """
    from mocap_cli.describe import describe, render

    if path.is_dir():
        from formats import rawtake

        facts, lines = take_facts(path, bool(reading["allow_outside"]))
        click.echo(json.dumps(facts, indent=2) if as_json else printable("\n".join([rawtake.render_take(facts), *lines])))
        return
    from formats import bodies

    if bodies.sniff(path):  # a Kinect body recording of another recorder: its people, not a skeleton
        facts = bodies.describe(bodies.read(path))
        click.echo(json.dumps(facts, indent=2) if as_json else printable(bodies.render(facts)))
        return
    facts = describe(read(path, scale=scale, **reading))
    click.echo(json.dumps(facts, indent=2) if as_json else printable(render(facts)))
