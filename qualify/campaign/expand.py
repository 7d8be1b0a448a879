"""Expand a campaign into run specifications: the matrix, then Monte Carlo draws.

A run specification is plain JSON data holding everything one run needs
(resolved rig, controller, load, profile, criteria, seed), so a worker process
can execute it alone and the same specification always gives the same
numbers. Order and seeds depend only on the campaign, never on how many
workers run it.

Matrix order: profile x load x controller x parameter axes in file order.
Monte Carlo draw i disperses the parameters with PCG64(SeedSequence([seed, i]))
in sorted path order, the same at every matrix point (common random numbers:
controller i and controller j meet the same dispersed rig, so comparisons
are paired). Each run's own seed (sensor noise) comes from
SeedSequence([seed, i, p]) for matrix point p.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import TypeAdapter, ValidationError

from qualify.campaign.loader import CampaignError, LoadedCampaign, printable
from qualify.campaign.schema import (
    ADAPTERS,
    SELECTOR_AXES,
    Dispersion,
    SineTorqueReference,
)
from qualify.errors import ParameterError, QualifyError
from qualify.io.files import file_entry, sha256_of
from qualify.io.tables import cell_text
from qualify.loads import HingeTable
from qualify.profiles import RecordedProfile
from qualify.rig import Rig
from qualify.rig.params import override_problem

_ADAPTERS = {**ADAPTERS, "torque_reference": TypeAdapter(SineTorqueReference)}


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, as JSON-ready data."""

    id: str
    index: int
    seed: int
    parameters: dict[str, Any]  # what distinguishes this run: matrix choices and draws
    data: dict[str, Any]  # actuator, simulation, rig, controller, load, profile, ...
    inputs_sha256: str  # of what defines the simulation (data but its criteria) and its files
    criteria_sha256: str  # of the criteria it is judged on


def input_files(data: dict[str, Any]) -> list[str]:
    """The files a run's specification reads (recorded profile, hinge-moment table)."""
    files = []
    if data.get("profile") and data["profile"].get("type") == "recorded":
        files.append(data["profile"]["file"])
    coefficients = (data.get("load") or {}).get("coefficients") or {}
    if coefficients.get("type") == "table":
        files.append(coefficients["file"])
    return files


def campaign_inputs(loaded: LoadedCampaign, specs: list[RunSpec]) -> list[dict[str, Any]]:
    """Every file the campaign's runs are made from: the campaign, its rig file and each
    profile and table file, with role, size and SHA-256 (sorted by role, then path)."""
    named = {(str(loaded.path.resolve()), "campaign")}
    if loaded.campaign.rig.from_file is not None:
        named.add((str(loaded.campaign.rig.from_file), "rig"))
    for spec in specs:
        if spec.data.get("profile") and spec.data["profile"].get("type") == "recorded":
            named.add((spec.data["profile"]["file"], "profile"))
        coefficients = (spec.data.get("load") or {}).get("coefficients") or {}
        if coefficients.get("type") == "table":
            named.add((coefficients["file"], "table"))
    order = {"campaign": 0, "rig": 1, "profile": 2, "table": 3}
    return [
        {"role": role, "path": path, **file_entry(Path(path))}
        for path, role in sorted(named, key=lambda item: (order[item[1]], item[0]))
    ]


def _json_digest(data: Any) -> hashlib._Hash:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode())


def inputs_digest(data: dict[str, Any]) -> str:
    """SHA-256 of what defines a run's simulation: its data but the criteria, and the
    contents of the files it reads."""
    digest = _json_digest({k: v for k, v in data.items() if k != "criteria"})
    for path in input_files(data):
        digest.update(sha256_of(path).encode())
    return digest.hexdigest()


def criteria_digest(data: dict[str, Any]) -> str:
    """SHA-256 of the criteria a run is judged on."""
    return _json_digest(data["criteria"]).hexdigest()


def _check_windows(loaded: LoadedCampaign, data: dict[str, Any], run_id: str) -> None:
    """Every criterion's window inside the run's duration (the profile's when not given)."""
    duration = data["simulation"].get("duration_s")
    if duration is None and data.get("profile"):
        duration = _ADAPTERS["profile"].validate_python(data["profile"]).duration_s
    if duration is None:
        return
    for i, k in enumerate(data["criteria"]):
        for bound in ("start_s", "end_s"):
            value = k[bound]
            if value is None:
                continue
            if value < duration if bound == "start_s" else value <= duration * (1 + 1e-12):
                continue
            raise CampaignError(
                f"{loaded.locate(f'criteria[{i}].window.{bound}')}: criteria[{i}] ({k['id']})"
                f".window.{bound}: {value:g} s is outside run {run_id}, which lasts "
                f"{duration:g} s; expected a window inside [0, {duration:g}] s"
            )


def _set_dotted(tree: dict[str, Any], dotted: list[str], value: Any) -> None:
    node = tree
    for key in dotted[:-1]:
        if not isinstance(node.get(key), dict):
            raise KeyError(key)
        node = node[key]
    if dotted[-1] not in node:
        raise KeyError(dotted[-1])
    node[dotted[-1]] = value


def _get_dotted(tree: dict[str, Any], dotted: list[str]) -> Any:
    node: Any = tree
    for key in dotted:
        if not isinstance(node, dict) or key not in node:
            raise KeyError(key)
        node = node[key]
    return node


def _files_resolved(model: Any, loaded: LoadedCampaign, field: str, where: str) -> Any:
    """The profile or load with its file paths made absolute against the campaign's folder
    (as the loader does for the campaign's own), each file checked to be readable (and,
    with ``--confine``, inside the campaign's folder)."""
    base = loaded.path.resolve().parent
    if isinstance(model, RecordedProfile):
        model = model.model_copy(update={"file": base / model.file})
        file, reader = model.file, model.load
    elif isinstance(getattr(model, "coefficients", None), HingeTable):
        table = model.coefficients.model_copy(update={"file": base / model.coefficients.file})
        model = model.model_copy(update={"coefficients": table})
        file, reader = table.file, table.splines
    else:
        return model
    loaded.check_confined(file, field)
    try:
        reader()
    except QualifyError as exc:
        raise CampaignError(f"{where}: {exc}") from None
    return model


def _apply(
    data: dict[str, Any], path: str, value: Any, prefix: str, loaded: LoadedCampaign, field: str
) -> None:
    """Set a parameter path (rig.x.y, controller.z, ...) in a run's data, validating it.

    ``prefix`` starts every error message, e.g. ``campaigns/x.yaml:12: matrix.``.
    """
    prefix = prefix + printable(path)  # a key may hold a newline: it must not split the line
    root, *rest = path.split(".")
    if not rest:
        raise CampaignError(f"{prefix}: expected a path to a parameter inside {root}")
    if root == "rig":
        try:
            rig = Rig.model_validate(data["rig"]).with_overrides({".".join(rest): value})
        except ParameterError as exc:
            raise CampaignError(f"{prefix}: {override_problem(exc)}") from None
        data["rig"] = rig.model_dump(mode="json")
        return
    if data.get(root) is None:
        raise CampaignError(f"{prefix}: this campaign has no {root}")
    tree = json.loads(json.dumps(data[root], default=str))
    try:
        _set_dotted(tree, rest, value)
    except KeyError as missing:
        raise CampaignError(f"{prefix}: no parameter {missing.args[0]!r} in the {root}") from None
    try:
        model = _ADAPTERS[root].validate_python(tree)
    except ValidationError as exc:
        problem = exc.errors()[0]["msg"].removeprefix("Value error, ")
        raise CampaignError(f"{prefix}: {problem} (got {cell_text(value)})") from None
    data[root] = _files_resolved(model, loaded, field, prefix).model_dump(mode="json")


def _nominal(data: dict[str, Any], path: str) -> float:
    root, *rest = path.split(".")
    value = _get_dotted(data[root], rest)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(path)
    return float(value)


def _draw(dispersion: Dispersion, nominal: float, rng: np.random.Generator) -> float:
    if dispersion.distribution == "normal":
        sigma = (
            dispersion.sigma
            if dispersion.sigma is not None
            else abs(nominal) * dispersion.sigma_pct / 100
        )
        z = rng.standard_normal()
        z = max(-dispersion.clip_sigma, min(dispersion.clip_sigma, z))
        return nominal + sigma * z
    if dispersion.spread_pct is not None:
        spread = abs(nominal) * dispersion.spread_pct / 100
        return float(rng.uniform(nominal - spread, nominal + spread))
    return float(rng.uniform(dispersion.low, dispersion.high))


def _label(value: Any) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value).lower()
    return re.sub(r"[^A-Za-z0-9_.=-]+", "-", text)


def expand(loaded: LoadedCampaign) -> list[RunSpec]:
    """All runs of the campaign, in a fixed order, each with a stable readable id."""
    c = loaded.campaign
    rate = c.simulation.control_rate_Hz
    storage = c.simulation.storage_rate_Hz or rate
    ratio = rate / storage
    if storage > rate or abs(ratio - round(ratio)) > 1e-9:
        raise CampaignError(
            f"{loaded.locate('simulation.storage_rate_Hz')}: simulation.storage_rate_Hz: "
            f"expected the control rate {rate:g} Hz divided by a whole number, got {storage:g}"
        )
    base = {
        "actuator": c.actuator,
        "simulation": c.simulation.model_dump(mode="json"),
        "rig": loaded.rig.model_dump(mode="json"),
        "torque_reference": c.torque_reference.model_dump(mode="json")
        if c.torque_reference
        else None,
        "criteria": [
            {
                "id": k.id,
                "requirement": k.requirement,
                "metric": k.metric,
                "limit": k.limit_value,
                "start_s": k.window.start_s,
                "end_s": k.window.end_s,
                "reading": k.reading,
                "min_yield_pct": k.min_yield_pct,
                "yield_confidence": k.yield_confidence,
            }
            for k in c.criteria
        ],
    }
    selectors: list[tuple[str, list[str]]] = []
    for axis, group in SELECTOR_AXES.items():
        names = list(c.matrix.get(axis, getattr(c, group)))
        selectors.append((axis, names or [None]))
    parameter_axes = [
        (path, values) for path, values in c.matrix.items() if path not in SELECTOR_AXES
    ]
    specs: list[RunSpec] = []
    choices = [names for _, names in selectors] + [values for _, values in parameter_axes]
    for point, combination in enumerate(itertools.product(*choices)):
        data = json.loads(json.dumps(base))
        parameters: dict[str, Any] = {}
        labels: list[str] = []
        for (axis, names), name in zip(selectors, combination, strict=False):
            group = getattr(c, SELECTOR_AXES[axis])
            data[axis] = group[name].model_dump(mode="json") if name is not None else None
            if name is not None:
                parameters[axis] = name
                if len(names) > 1:
                    labels.append(_label(name))
        for (path, _), value in zip(parameter_axes, combination[len(selectors) :], strict=True):
            where = f"{loaded.locate(f'matrix.{path}')}: matrix."
            _apply(data, path, value, where, loaded, f"matrix.{path}")
            parameters[path] = value
            labels.append(f"{path.split('.')[-1]}={_label(value)}")
        _check_windows(loaded, data, "-".join(labels) or "nominal")
        draws = c.monte_carlo.runs if c.monte_carlo else 1
        for draw in range(draws):
            run = json.loads(json.dumps(data))
            run_parameters = dict(parameters)
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([c.seed, draw])))
            if c.monte_carlo:
                for path in sorted(c.monte_carlo.dispersions):
                    field = f"monte_carlo.dispersions.{path}"
                    where = f"{loaded.locate(field)}: monte_carlo.dispersions."
                    try:
                        nominal = _nominal(run, path)
                    except (KeyError, TypeError):
                        raise CampaignError(
                            f"{where}{printable(path)}: expected a numeric parameter"
                        ) from None
                    value = _draw(c.monte_carlo.dispersions[path], nominal, rng)
                    _apply(run, path, value, where, loaded, field)
                    run_parameters[path] = value
            own = np.random.Generator(
                np.random.PCG64(np.random.SeedSequence([c.seed, draw, point]))
            )
            seed = int(own.integers(0, 2**62))
            run["seed"] = seed
            run_labels = [*labels, f"mc{draw:04d}"] if c.monte_carlo else labels
            run_id = "-".join(run_labels) or "nominal"
            specs.append(
                RunSpec(
                    id=run_id,
                    index=len(specs),
                    seed=seed,
                    parameters=run_parameters,
                    data=run,
                    inputs_sha256=inputs_digest(run),
                    criteria_sha256=criteria_digest(run),
                )
            )
    ids = [s.id for s in specs]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise CampaignError(
            f"{loaded.locate('matrix')}: matrix: run ids repeat: {', '.join(twice[:3])}"
        )
    return specs
