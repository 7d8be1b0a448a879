"""The run matrix of a campaign: which parts each run has, and which axes reach it.

A run is a selection of one profile, one load and one controller (each may be
absent: a locked rig without a profile, a campaign driven by its torque
reference). A campaign with both loads and a ``torque_reference`` has the torque
reference as one more choice of the load axis, named ``torque_reference``: those
runs track the sine directly, the others a load calculated from the angle.

A parameter axis (``matrix:``) or a dispersion (``monte_carlo.dispersions:``)
names a part of a run: ``rig.*`` every run; ``profile.*``, ``load.*``,
``controller.*`` and ``torque_reference.*`` every run that has that part;
``profiles.<name>.*``, ``loads.<name>.*``, ``controllers.<name>.*`` the runs of
that profile, load or controller only. An axis multiplies the runs it reaches
and leaves the others single, so sweeping one profile's parameter next to
another profile needs no copy of either.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from typing import Any

from qualify.campaign.schema import LOAD_REFERENCE, NAMED_ROOTS, SELECTOR_AXES, Campaign


def part_of(path: str) -> tuple[str, str | None, str]:
    """``(part, name, inside)`` of a parameter path: ``profiles.chirp.end_Hz`` is
    ``("profile", "chirp", "end_Hz")``, ``rig.shaft.x`` is ``("rig", None, "shaft.x")``."""
    root, _, rest = path.partition(".")
    if root in NAMED_ROOTS:
        name, _, inside = rest.partition(".")
        return NAMED_ROOTS[root], name, inside
    return root, None, rest


def run_path(path: str) -> str:
    """The path inside a run's data: ``profiles.chirp.end_Hz`` is ``profile.end_Hz``."""
    part, _, inside = part_of(path)
    return f"{part}.{inside}" if inside else part


def selector_names(campaign: Campaign, axis: str) -> list[str | None]:
    """The choices of a selector axis (profile, load, controller), in matrix order."""
    if axis in campaign.matrix:
        return list(campaign.matrix[axis])
    names: list[str | None] = list(getattr(campaign, SELECTOR_AXES[axis]))
    if axis == "load" and names and campaign.torque_reference is not None:
        names.append(LOAD_REFERENCE)  # a campaign of loads and a torque reference
    return names or [None]


def selections(campaign: Campaign) -> Iterator[dict[str, str | None]]:
    """Every choice of profile, load and controller, profile first, in matrix order."""
    axes = list(SELECTOR_AXES)
    for names in itertools.product(*(selector_names(campaign, axis) for axis in axes)):
        yield dict(zip(axes, names, strict=True))


def has_torque_reference(campaign: Campaign, selection: dict[str, str | None]) -> bool:
    """Whether the runs of a selection track the campaign's torque reference."""
    if campaign.torque_reference is None:
        return False
    return not campaign.loads or selection["load"] == LOAD_REFERENCE


def reaches(campaign: Campaign, path: str, selection: dict[str, str | None]) -> bool:
    """Whether a parameter path names a part that the runs of ``selection`` have."""
    part, name, _ = part_of(path)
    if part == "rig":
        return True
    if part == "torque_reference":
        return has_torque_reference(campaign, selection)
    chosen = selection.get(part)
    if chosen is None or (part == "load" and chosen == LOAD_REFERENCE):
        return False
    return name is None or chosen == name


def parameter_axes(campaign: Campaign) -> list[tuple[str, list[Any]]]:
    """The matrix's parameter axes (every key but the selectors), in file order."""
    return [(path, values) for path, values in campaign.matrix.items() if path not in SELECTOR_AXES]


def count_runs(campaign: Campaign) -> int:
    """How many simulated runs the campaign expands to, counted without expanding them (its
    measured runs are one a log file)."""
    if not campaign.simulates:
        return 0
    axes = parameter_axes(campaign)
    points = sum(
        math.prod(len(values) for path, values in axes if reaches(campaign, path, selection))
        for selection in selections(campaign)
    )
    return points * (campaign.monte_carlo.runs if campaign.monte_carlo else 1)
