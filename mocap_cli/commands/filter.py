"""``mocap filter``: smooth jitter out of a take; the options come from the filters'
own parameter definitions (``mocap_cli.filters.PARAMETERS``)."""

from __future__ import annotations

import click

from mocap_cli.commands.common import (check_output, force_option, groups_option, input_options, output_option, read,
                                       source_argument, split_groups, write)
from mocap_cli.filters import METHODS, PARAMETERS
from mocap_cli.terminal import printable


def parameter_options(f):
    """One click option per parameter name, its help naming each method that takes it."""
    by_name: dict[str, list] = {}
    for method, params in PARAMETERS.items():
        for p in params:
            by_name.setdefault(p.name, []).append((method, p))
    for name, uses in reversed(list(by_name.items())):
        p = uses[0][1]
        kind = click.Choice(p.choices) if p.choices else str if p.words else int if p.integer else float
        text = "; ".join(f"{m}: {q.help}" + (f" [{q.default}]" if q.default is not None else "") for m, q in uses)
        f = click.option(p.option, name, type=kind, help=text + f" ({p.range_text()}).")(f)
    return f


@click.command("filter", short_help="Smooth jitter out of a take.")
@source_argument
@output_option
@click.option("--method", type=click.Choice(METHODS), default="one-euro", show_default=True,
              help="Causal (one-euro, holt) or zero-phase (butterworth, savgol).")
@parameter_options
@groups_option
@click.option("--report", is_flag=True, help="Print jitter before/after and the largest change, per group.")
@input_options
@force_option
def command(source, target, method, groups, report, force, reading, **params):
    """Filter jitter from SOURCE's rotations and translations into the output.

    Missing samples (confidence 0) are bridged, not smeared into their
    neighbours. The causal filters add little lag and suit live use; the
    zero-phase ones add none but need the whole take.

    \b
    Examples:
      mocap filter take.bvh -o smooth.bvh --method one-euro --min-cutoff 1 --beta 0.5 --report
      mocap filter take.usdc -o smooth.usdc --method butterworth --cutoff 6
      mocap filter take.anim -o smooth.anim --method holt --preset kinect-v2 --groups body
    """
    from mocap_cli.report import change_report, render_change
    from mocap_cli.steps import Filter

    step = Filter(method, split_groups(groups), {k: v for k, v in params.items() if v is not None})
    check_output(source, target, force)
    motion = read(source, **reading)
    out = step(motion)
    if report:
        click.echo(printable(render_change(change_report(motion, out))))
        auto = out.meta["filter"].get("chosen_cutoff_hz")
        if auto:
            click.echo("cutoff chosen by Winter's residual analysis: "
                       + ", ".join(f"{hz:.2f} Hz for {what}" for what, hz in auto.items()))
    write(target, out, force)
