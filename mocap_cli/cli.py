"""The ``mocap`` command line: the group, lazy loading of its commands, and the one
place where failures become one ``error:`` line.

Each command lives in ``mocap_cli/commands/<name>.py`` and is imported only when
it runs, so ``mocap --help`` loads neither numpy nor pxr.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import traceback

import click

from devices.errors import DeviceError
from formats.errors import FormatError
from mocap_cli.errors import InputError, ParamError, message
from mocap_cli.terminal import printable

EXIT_BAD_INPUT = 2
EXIT_BUG = 70  # EX_SOFTWARE: an internal error, not the user's input
EXIT_PIPE = 141  # 128 + SIGPIPE, as a shell reports a writer whose reader went away

# name -> (module, short help); the short help is here so that listing commands imports none
COMMANDS = {
    "info": ("mocap_cli.commands.info", "Describe an animation file or a raw take."),
    "convert": ("mocap_cli.commands.convert", "Convert between .anim, BVH, USD, FBX and glTF."),
    "batch": ("mocap_cli.commands.batch", "Convert and clean many files, on every core or a Dask cluster."),
    "filter": ("mocap_cli.commands.filter", "Smooth jitter out of a take."),
    "limits": ("mocap_cli.commands.limits", "Enforce anatomical joint limits."),
    "feet": ("mocap_cli.commands.feet", "Put a take on its floor and lock its standing feet."),
    "retarget": ("mocap_cli.commands.retarget", "Transfer a take onto another skeleton."),
    "devices": ("mocap_cli.commands.devices", "List the capture devices connected."),
    "record": ("mocap_cli.commands.record", "Record the devices' raw streams to a take directory."),
    "solve": ("mocap_cli.commands.solve", "Solve a raw take into animation of the thesis performer."),
    "live": ("mocap_cli.commands.live", "Solve while recording and stream the performer over VMC."),
    "stream": ("mocap_cli.commands.stream", "Replay a file as VMC (OSC over UDP) in real time."),
    "view": ("mocap_cli.commands.view", "Write a self-contained 3-D player page (HTML) of a take."),
    "preview": ("mocap_cli.commands.preview", "Draw a stick-figure preview (PNG contact sheet or MP4)."),
    "demo": ("mocap_cli.commands.demo", "The embedded default: simulate, record, solve, filter, limit, write."),
}


class Main(click.Group):
    """Loads commands lazily; turns bad input into one ``error:`` line (exit 2) and a
    bug into one line that says so (exit 70); ``--debug`` shows tracebacks."""

    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        command = importlib.import_module(COMMANDS[name][0]).command
        command.name = name
        return command

    def resolve_command(self, ctx, args):
        """A mistyped command is one error line that names the nearest ones."""
        name = args[0] if args else ""
        if name and not name.startswith("-") and name not in COMMANDS:
            import difflib

            near = difflib.get_close_matches(name, list(COMMANDS), n=2, cutoff=0.6)
            hint = f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ""
            raise click.UsageError(f"no command {name!r}{hint}", ctx)
        return super().resolve_command(ctx, args)

    def format_commands(self, ctx, formatter):
        with formatter.section("Commands"):
            formatter.write_dl([(name, short) for name, (_, short) in COMMANDS.items()])

    def invoke(self, ctx):
        from mocap_cli.commands.common import UserError

        debug = bool(ctx.params.get("debug"))
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.Abort, KeyboardInterrupt, UserError):
            raise
        except BrokenPipeError:  # whoever read our output is gone (| head): what was written stays, quietly
            _quiet_output()
            raise click.exceptions.Exit(EXIT_PIPE) from None
        except click.UsageError as e:
            where = f" (see '{e.ctx.command_path} --help')" if e.ctx else ""
            raise UserError(e.format_message() + where) from None
        except click.ClickException:
            raise
        except ParamError as e:  # a step's own range check: reported as click reports an option
            raise UserError(click.BadParameter(e.message, ctx, param_hint=f"'--{e.name.replace('_', '-')}'")
                            .format_message()) from None
        except (FormatError, DeviceError, InputError, ImportError, OSError) as e:
            if debug:
                traceback.print_exc()
            raise UserError(message(e)) from None
        except Exception as e:
            if debug:
                traceback.print_exc()
            bug = click.ClickException(f"internal error, a bug in mocap: {type(e).__name__}: {message(e)}; "
                                       "run 'mocap --debug ...' for the traceback and report it")
            bug.exit_code = EXIT_BUG
            bug.show = lambda file=None: click.echo(printable(f"error: {bug.format_message()}"), err=True)
            raise bug from None


def _quiet_output() -> None:
    """stdout and stderr to /dev/null, so nothing more fails on the closed pipe (not even at exit)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            os.dup2(devnull, stream.fileno())


def _terminate(signum, frame):
    """SIGTERM unwinds like Ctrl-C, so atomic writers remove their temporary files."""
    raise KeyboardInterrupt


@click.group(cls=Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.version_option(package_name="mocap-cli")
def cli(debug):
    """Low-budget performance capture: record Kinect v2, 5DT gloves and a webcam; solve,
    inspect, convert, filter, limit and retarget skeletal animation in the thesis
    .anim format, BVH, USD, FBX and glTF.

    \b
    Examples:
      mocap info take.bvh
      mocap convert take.bvh -o take.usda
      mocap filter take.anim -o smooth.anim --method one-euro --report
      mocap limits smooth.anim -o final.anim --report
      mocap retarget cmu.bvh --to performer -o take.anim
      mocap demo
    """


def _debug_first(argv: list[str]) -> list[str]:
    """``--debug`` anywhere (``mocap convert a -o b --debug``) as the group's option."""
    end = argv.index("--") if "--" in argv else len(argv)
    if "--debug" not in argv[:end]:
        return argv
    return ["--debug"] + [a for a in argv[:end] if a != "--debug"] + argv[end:]


def main(argv=None):
    signal.signal(signal.SIGTERM, _terminate)
    argv = _debug_first(list(sys.argv[1:] if argv is None else argv))
    try:
        code = cli.main(args=argv, prog_name="mocap", standalone_mode=False)
    except click.exceptions.Exit as e:
        code = e.exit_code
    except click.ClickException as e:
        if isinstance(e, click.UsageError) and type(e).show is click.UsageError.show:
            click.echo(f"error: {e.format_message()} (see 'mocap --help')", err=True)
        else:
            e.show()
        code = e.exit_code
    except (click.Abort, KeyboardInterrupt):
        click.echo("error: interrupted", err=True)
        code = 130
    except BrokenPipeError:
        _quiet_output()
        code = EXIT_PIPE
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
