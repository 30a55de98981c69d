"""Processing steps: each holds its parameters (checked when it is made, before any
work) and maps a ``Motion`` to a new one.

``convert``, ``filter``, ``limits``, ``feet``, ``retarget``, ``solve``, ``batch``, ``demo``
and the benchmarks compose these same steps, so a default lives in one place:

>>> pipeline = [Filter("butterworth"), Limits()]
>>> motion = run(pipeline, motion)
"""

from __future__ import annotations

from dataclasses import dataclass, field

from formats.motion import Motion, Skeleton
from mocap_cli.errors import InputError


def _check_groups(motion: Motion, groups) -> None:
    unknown = [g for g in groups or () if g not in motion.groups]
    if unknown:
        raise InputError(f"--groups: unknown group(s) {', '.join(unknown)}; this take has "
                         f"{', '.join(motion.groups)}")


@dataclass(frozen=True)
class Filter:
    """Jitter filter ``method`` over the joints of ``groups`` (None: all), with its
    parameters (``mocap_cli.filters.PARAMETERS``: defaults for those not given)."""

    method: str
    groups: tuple[str, ...] | None = None
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        from mocap_cli.filters import parameters

        object.__setattr__(self, "params", parameters(self.method, **self.params))

    def __call__(self, motion: Motion) -> Motion:
        from mocap_cli.filters import filter_motion

        _check_groups(motion, self.groups)
        return filter_motion(motion, self.method, self.groups, **self.params)


@dataclass(frozen=True)
class Limits:
    """Anatomical joint limits of the thesis performer: the twist moved where the anatomy
    has it (``align_anatomy``, no world pose changes), then every rotation outside its
    limit made the nearest allowed one. ``table``: a JSON file replacing joints of the
    shipped table. The violations found are in ``meta["limits_report"]``."""

    table: str | None = None
    groups: tuple[str, ...] | None = None
    ROUNDS = 4

    def __post_init__(self):
        from mocap_cli import limits as lim

        object.__setattr__(self, "_table", lim.load_table(self.table))

    def __call__(self, motion: Motion) -> Motion:
        from formats import skeletons
        from mocap_cli import limits as lim

        if not skeletons.is_performer(motion.skeleton):
            raise InputError("the joint limits are for the thesis performer's skeleton, and this take has "
                             f"another ({len(motion.skeleton)} joints, root {motion.skeleton.names[0]!r}): "
                             "retarget it first (mocap retarget SOURCE --to performer -o take.anim)")
        _check_groups(motion, self.groups)
        # Clamping a parent's twist can turn its hinge child off its axis again: align and
        # enforce until nothing is outside (a few rounds; the report is the first round's).
        report = None
        for _ in range(self.ROUNDS):
            motion, violations = lim.enforce(lim.align_anatomy(motion, self._table), self._table, self.groups)
            report = violations if report is None else report
            if not violations:
                break
        return motion.replace(meta={**motion.meta, "limits_report": report})


@dataclass(frozen=True)
class Feet:
    """The take put on its floor (``floor``: its height in metres; None: found from the
    standing toes) and each foot locked where it landed while it stands (``mocap_cli.feet``).
    The floor, the contacts and the slide before and after are in ``meta["feet"]``."""

    floor: float | None = None

    def __call__(self, motion: Motion) -> Motion:
        from mocap_cli.feet import feet
        from mocap_cli.solve.engine import root_under_hips

        return root_under_hips(feet(motion, self.floor))  # the performer's Root back on the new floor


@dataclass(frozen=True)
class Retarget:
    """Transfer onto ``target`` (a skeleton, with the layout ``target_meta`` of the file it
    came from) through a shared T-pose; ``user_map`` adds source -> target joint names."""

    target: Skeleton
    user_map: dict | None = None
    target_meta: dict | None = None

    def __call__(self, motion: Motion) -> Motion:
        from mocap_cli.retarget import retarget

        return retarget(motion, self.target, self.user_map, self.target_meta)


@dataclass(frozen=True)
class Resample:
    """A uniform timeline at ``fps`` frames per second (slerp for rotations)."""

    fps: float

    def __post_init__(self):
        if not self.fps > 0:
            raise InputError(f"--fps: expected a rate above 0, found {self.fps:g}")

    def __call__(self, motion: Motion) -> Motion:
        return motion.resample(self.fps)


def run(steps, motion: Motion) -> Motion:
    """``motion`` through every step in order."""
    for step in steps:
        motion = step(motion)
    return motion
