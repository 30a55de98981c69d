"""What the commands share: the one-line user error, output checks, options, reading
and writing with warnings and progress."""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path

import click

import formats
from mocap_cli.progress import progress
from mocap_cli.terminal import printable

EXIT_BAD_INPUT = 2

# the known cameras of --fov (lens.LENSES), named here so that --help need not import it
LENS_NAMES = ("kinect-v2, logitech-c920, logitech-c922, logitech-c270, logitech-brio, lifecam-hd-3000, "
              "razer-kiyo")
# MediaPipe's landmark models of --pose-model (pose.MODELS), named here for the same reason
POSE_MODELS = ("lite", "full", "heavy")


class UserError(click.ClickException):
    """A problem the user can fix; printed as one ``error:`` line, exit 2."""

    exit_code = EXIT_BAD_INPUT

    def show(self, file=None):
        click.echo(printable(f"error: {self.format_message()}"), err=True)


def warn(motion) -> None:
    for w in motion.meta.get("warnings", []):
        click.echo(printable(f"warning: {w}"), err=True)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return b.exists() and os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def check_output(source: Path, target: Path, force: bool, known_format: bool = True) -> None:
    """Refuse to write over the input, over an existing file without --force, into a
    missing folder, or (``known_format``) to an extension no format writes."""
    if _same_file(source, target) or source.resolve() == target.resolve():
        raise UserError(f"{target}: is the input; refusing to write over it")
    if target.exists() and not force:
        raise UserError(f"{target}: exists; pass --force to replace it")
    if not target.parent.is_dir():
        raise UserError(f"{target}: the folder {target.parent} does not exist")
    if known_format:
        formats.lookup(target)  # an unknown output extension fails before any work


def read(source: Path, **options):
    """``formats.read`` with the reading options given (None: not given) and its warnings shown."""
    motion = formats.read(source, **{k: v for k, v in options.items() if v is not None})
    warn(motion)
    return motion


def parsed_by(parse):
    """A click callback giving ``parse(value)`` (None passes), its ValueError as the option's
    one-line bad value."""
    def callback(ctx, param, value):
        if value is None:
            return None
        try:
            return parse(value)
        except ValueError as e:
            raise click.BadParameter(str(e), ctx, param) from None
    return callback


def _parse_units(value):
    from formats.units import parse_units

    return parse_units(value)


_units = parsed_by(_parse_units)


def input_options(f):
    """The options every reading command has (the input's units, up axis, USD skeleton and
    take), handed to the command as one ``reading`` dict for ``read(source, **reading)``."""

    @functools.wraps(f)
    def command(*args, units, up, skeleton, take, allow_outside, **kwargs):
        return f(*args, reading={"units": units, "up": up, "skeleton": skeleton, "take": take,
                                 "allow_outside": allow_outside or None}, **kwargs)

    command = click.option("--allow-outside", is_flag=True,
                           help="Let the input read files outside its own folder (glTF buffers, USD layers): "
                                "only for a file you trust.")(command)

    command = click.option("--take", metavar="NAME",
                           help="The take to read: an FBX animation stack or a glTF animation, by name "
                                "(default: the file's active or first one).")(command)
    command = click.option("--skeleton", metavar="PRIM",
                           help="The USD Skeleton to read (default: the first with joints).")(command)
    command = click.option("--up", type=click.Choice(["y", "z"], case_sensitive=False), default=None,
                           help="The input's up axis (default: from the file, or detected from the rig).")(command)
    return click.option("--units", callback=_units, metavar="UNIT",
                        help="The input's unit: m, dm, cm, mm, in, cmu or metres per unit "
                             "(default: from the file, or detected from the rig's size).")(command)


def write(target: Path, motion, force: bool = False, **options) -> None:
    """Write ``target`` atomically; an existing one only with ``force``."""
    if target.suffix.lower() == ".anim" and len(motion.groups.get("image", ())):
        click.echo(f"warning: {printable(target.name)}: .anim holds the thesis's sections only: the camera's 2-D "
                   "landmarks (group image) are not written", err=True)
    with progress(f"writing {target.name}", motion.frames) as update:
        formats.write(target, motion, progress=update, replace=force, **options)
    from mocap_cli.describe import counted

    click.echo(printable(f"wrote {target}: {counted(motion)}"), err=True)


def split_groups(value: str | None):
    """``body,face`` -> ``("body", "face")``; None for all."""
    return tuple(g.strip() for g in value.split(",") if g.strip()) if value else None


output_option = click.option("-o", "--output", "target", required=True,
                             type=click.Path(dir_okay=False, path_type=Path), help="Output file.")
force_option = click.option("--force", is_flag=True, help="Replace the output if it exists.")
source_argument = click.argument("source", type=click.Path(exists=True, dir_okay=False, path_type=Path))
groups_option = click.option("--groups", help="Comma-separated groups (body,hand_left,hand_right,face); default all.")


def load_map(path: Path | None) -> dict | None:
    """A user's joint map: a JSON object of source joint -> target joint names, or the file
    ``--map-out`` writes (that object under ``"joints"``, beside what made it)."""
    if path is None:
        return None
    try:
        user_map = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise UserError(f"{path}:{e.lineno}: expected a JSON object of joint names ({e.msg})") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: expected a JSON object of joint names (the file is not UTF-8 text)") from None
    if isinstance(user_map, dict) and isinstance(user_map.get("joints"), dict):
        user_map = user_map["joints"]
    if not isinstance(user_map, dict) or not all(isinstance(v, str) for v in user_map.values()):
        raise UserError(f"{path}: expected a JSON object of source joint -> target joint names")
    return user_map


def save_map(path: Path, info: dict, source: Path, target: str, force: bool) -> None:
    """Write the joint map a retarget used (``meta["retarget"]``) where ``--map`` reads it."""
    from formats.atomic import atomic_open

    doc = {"about": "mocap's joint map: source joint -> target joint; give it back with --map",
           "source": str(source), "target": target,
           "joints": {s: t for t, s in info["pairs"].items()},
           "confidence": {info["pairs"][t]: c for t, c in info["confidence"].items()}}
    with atomic_open(path, "w", replace=force) as f:
        f.write(json.dumps(doc, indent=1, ensure_ascii=False) + "\n")


map_option = click.option("--map", "map_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                          help="JSON object of source joint -> target joint names (or a --map-out file), adding to "
                               "and replacing the automatic matching.")
map_out_option = click.option("--map-out", "map_out", type=click.Path(dir_okay=False, path_type=Path),
                              help="Write the joint map used (source -> target, with each pair's confidence) as "
                                   "JSON that --map reads.")
