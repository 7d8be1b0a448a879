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
SeedSequence([seed, i, *words]), words the first 128 bits of the SHA-256 of its
matrix point's id (the run id without its mcNNNN): a run keeps its seed when
values are added to or removed from an axis, wherever it then stands.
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

from qualify.baselines import RESULTS_FILE, criterion_baseline
from qualify.campaign.loader import CampaignError, LoadedCampaign, printable
from qualify.campaign.matrix import (
    has_torque_reference,
    parameter_axes,
    part_of,
    reaches,
    run_path,
    selections,
    selector_names,
)
from qualify.campaign.schema import (
    ADAPTERS,
    LOAD_REFERENCE,
    PARTS,
    SELECTOR_AXES,
    Dispersion,
    SineTorqueReference,
)
from qualify.errors import ParameterError, QualifyError
from qualify.io.files import file_entry, sha256_of
from qualify.loads import HingeTable
from qualify.profiles import RecordedProfile
from qualify.rig import Rig
from qualify.rig.params import override_problem, servo_period
from qualify.validation import describe, get_parameter, set_parameter

# the parts of a run's data a parameter path may name but the rig, and their validators
_PARTS = {**PARTS, "torque_reference": SineTorqueReference}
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


def _role_files(data: dict[str, Any]) -> list[tuple[str, str]]:
    """The files a run's specification reads, each with its role (profile, table, log)."""
    files = []
    if data.get("measured"):
        files.append((data["measured"]["file"], "log"))
    if data.get("profile") and data["profile"].get("type") == "recorded":
        files.append((data["profile"]["file"], "profile"))
    coefficients = (data.get("load") or {}).get("coefficients") or {}
    if coefficients.get("type") == "table":
        files.append((coefficients["file"], "table"))
    return files


def input_files(data: dict[str, Any]) -> list[str]:
    """The files a run's specification reads (recorded profile, hinge-moment table, log)."""
    return [file for file, _ in _role_files(data)]


def campaign_inputs(loaded: LoadedCampaign, specs: list[RunSpec]) -> list[dict[str, Any]]:
    """Every file the campaign's runs are made from or judged against: the campaign, its rig
    file, each profile, table and log file and each baseline's results.json, with role, size
    and SHA-256 (sorted by role, then path)."""
    named = {(str(loaded.path.resolve()), "campaign")}
    if loaded.campaign.rig.from_file is not None:
        named.add((str(loaded.campaign.rig.from_file), "rig"))
    for spec in specs:
        named.update(_role_files(spec.data))
    named.update((str(folder / RESULTS_FILE), "baseline") for folder in loaded.baselines)
    order = {"campaign": 0, "rig": 1, "profile": 2, "table": 3, "log": 4, "baseline": 5}
    return [
        {"role": role, "path": path, **file_entry(Path(path))}
        for path, role in sorted(named, key=lambda item: (order[item[1]], item[0]))
    ]


def _with_baselines(loaded: LoadedCampaign, data: dict[str, Any], run_id: str) -> None:
    """Give each baseline criterion of a run its baseline's folder, accepted hash and what
    the baseline holds of this run (:func:`qualify.baselines.criterion_baseline`)."""
    by_id = {k.id: k.baseline for k in loaded.campaign.criteria if k.baseline}
    for k in data["criteria"]:
        if k["id"] in by_id:
            folder = by_id[k["id"]].folder
            k["baseline"] = criterion_baseline(loaded.baselines[folder], k, run_id)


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


def _check_windows(
    loaded: LoadedCampaign, data: dict[str, Any], judged: list[tuple[int, dict]], run_id: str
) -> None:
    """Every window of the criteria judging a run (with their indices in the campaign)
    inside the run's duration (the profile's when not given)."""
    duration = data["simulation"].get("duration_s")
    if duration is None and data.get("profile"):
        duration = _ADAPTERS["profile"].validate_python(data["profile"]).duration_s
    if duration is None:
        return
    for i, k in judged:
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


def _root(data: dict[str, Any], path: str, prefix: str) -> tuple[str, str]:
    """The part of a run's data a parameter path names (rig, controller, ...) and the path
    inside it; ``prefix`` (ending with the path) starts every error message."""
    root, _, inside = path.partition(".")
    if not inside:
        raise CampaignError(f"{prefix}: expected a path to a parameter inside {root}")
    if data.get(root) is None:
        raise CampaignError(f"{prefix}: this campaign has no {root}")
    return root, inside


def _apply(
    data: dict[str, Any],
    assignments: dict[str, Any],
    prefix: str,
    loaded: LoadedCampaign,
    field: str,
    selection: dict[str, str | None],
) -> None:
    """Set parameter paths (rig.x.y, controller.z, ...) in a run's data, every path of a
    part before the part is validated (so that a constraint between two parameters is
    checked on both new values); ``prefix`` starts every error message."""
    by_part: dict[str, dict[str, Any]] = {}
    for path, value in assignments.items():
        root, inside = _root(data, path, prefix)
        by_part.setdefault(root, {})[inside] = value
    for root, values in by_part.items():
        named = f"in {root} {selection[root]!r}: " if selection.get(root) else ""
        if root == "rig":
            try:
                rig = Rig.model_validate(data["rig"]).with_overrides(values)
            except ParameterError as exc:
                raise CampaignError(f"{prefix}: {override_problem(exc)}") from None
            data["rig"] = rig.model_dump(mode="json")
            continue
        tree = json.loads(json.dumps(data[root], default=str))
        for inside, value in values.items():
            try:
                set_parameter(tree, inside, value)
            except ParameterError as exc:
                raise CampaignError(f"{prefix}: {named}{exc}") from None
        try:
            model = _ADAPTERS[root].validate_python(tree)
        except ValidationError as exc:
            problem = describe(exc.errors()[0], _PARTS[root], tree)
            raise CampaignError(f"{prefix}: {named}{problem}") from None
        data[root] = _files_resolved(model, loaded, field, prefix).model_dump(mode="json")


def _nominal(data: dict[str, Any], path: str, prefix: str) -> float:
    """The nominal value of the numeric parameter a dispersion names."""
    root, inside = _root(data, path, prefix)
    try:
        value = get_parameter(data[root], inside)
    except ParameterError as exc:
        raise CampaignError(f"{prefix}: {exc}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CampaignError(f"{prefix}: expected a numeric parameter")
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


def id_words(run_id: str) -> list[int]:
    """A run's (or matrix point's) part of its seed: four 32-bit words of its id's SHA-256,
    so a seed follows the run, not its position in the campaign."""
    digest = hashlib.sha256(run_id.encode()).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]


MAX_REDRAWS = 100  # monte_carlo.invalid_draws: redraw gives up after this many


def _dispersed(
    loaded: LoadedCampaign,
    run: dict[str, Any],
    selection: dict[str, str | None],
    rng: np.random.Generator,
    run_id: str,
) -> dict[str, float]:
    """Draw every dispersion of one Monte Carlo run, in sorted path order, and apply those
    that reach it together (a constraint between two dispersed parameters is checked on
    their drawn values). A path that does not reach this run is drawn all the same, so
    that every matrix point meets the same draws. A draw that breaks a constraint is an
    error naming the run and its values, or, with ``invalid_draws: redraw``, drawn
    again from the same stream (deterministic)."""
    c = loaded.campaign
    field = "monte_carlo.dispersions"
    for attempt in range(MAX_REDRAWS + 1):
        drawn: dict[str, float] = {}
        for path in sorted(c.monte_carlo.dispersions):
            spec = c.monte_carlo.dispersions[path]
            if reaches(c, path, selection):
                where = f"{loaded.locate(f'{field}.{path}')}: {field}.{printable(path)}"
                drawn[path] = _draw(spec, _nominal(run, run_path(path), where), rng)
            else:
                _draw(spec, 0.0, rng)  # the same variates as where it reaches
        values = ", ".join(f"{printable(p)} = {v:.6g}" for p, v in drawn.items())
        prefix = f"{loaded.locate(field)}: {field}: run {run_id} draws {values}"
        trial = dict(run)  # _apply replaces a part of the run whole, never edits it in place
        try:
            _apply(
                trial, {run_path(p): v for p, v in drawn.items()}, prefix, loaded, field, selection
            )
        except CampaignError as exc:
            if c.monte_carlo.invalid_draws == "error":
                raise CampaignError(
                    f"{exc}; change the dispersions, or set monte_carlo.invalid_draws: redraw"
                ) from None
            if attempt == MAX_REDRAWS:
                raise CampaignError(f"{exc}; and so {MAX_REDRAWS} redraws after it") from None
            continue
        run.update(trial)
        return drawn
    raise AssertionError("unreachable")  # the loop returns or raises


def _check_rates(loaded: LoadedCampaign, data: dict[str, Any], run_id: str) -> None:
    """The actuator's servo rate divides the control rate (else every run would fail)."""
    rate = data["simulation"]["control_rate_Hz"]
    try:
        servo_period(Rig.model_validate(data["rig"]), rate)
    except ParameterError as exc:
        raise CampaignError(
            f"{loaded.locate('simulation.control_rate_Hz')}: simulation.control_rate_Hz: "
            f"run {run_id}: rig {exc}"
        ) from None


def _selects(selection: dict[str, Any], parameters: dict[str, Any]) -> bool:
    """Whether a run with ``parameters`` matches a criterion's ``applies_to``."""
    for key, wanted in selection.items():
        values = wanted if isinstance(wanted, list) else [wanted]
        if key not in parameters or parameters[key] not in values:
            return False
    return True


def _judged_by(
    loaded: LoadedCampaign, criteria: list[dict], parameters: dict[str, Any], data: dict, run: str
) -> list[tuple[int, dict]]:
    """The criteria (with their indices in the campaign) that judge a run."""
    judged = []
    for i, (spec, k) in enumerate(zip(loaded.campaign.criteria, criteria, strict=True)):
        if not _selects(spec.applies_to, parameters):
            continue
        if k["metric"].startswith("double_ten") and data.get("torque_reference") is None:
            raise CampaignError(
                f"{loaded.locate(f'criteria[{i}]')}: criteria[{i}] ({k['id']}): double-ten "
                f"metrics need a torque_reference, and run {run} tracks a load; select the "
                f"runs with applies_to: {{load: {LOAD_REFERENCE}}}"
            )
        judged.append((i, k))
    return judged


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
                **({"baseline": k.baseline.settings()} if k.baseline else {}),
            }
            for k in c.criteria
        ],
    }
    multiple = {axis: len(selector_names(c, axis)) > 1 for axis in SELECTOR_AXES}
    axes = parameter_axes(c)
    dispersions = sorted(c.monte_carlo.dispersions) if c.monte_carlo else []
    reached: set[str] = set()
    used: set[int] = set()  # the criteria that judge some run
    specs: list[RunSpec] = []
    for selection in selections(c) if c.simulates else ():
        data = json.loads(json.dumps(base))
        parameters: dict[str, Any] = {}
        labels: list[str] = []
        for axis, name in selection.items():
            group = getattr(c, SELECTOR_AXES[axis])
            data[axis] = group[name].model_dump(mode="json") if name in group else None
            if name is not None:
                parameters[axis] = name
                if multiple[axis]:
                    labels.append(_label(name))
        if not has_torque_reference(c, selection):
            data["torque_reference"] = None
        own_axes = [(path, values) for path, values in axes if reaches(c, path, selection)]
        reached.update(path for path, _ in own_axes)
        for values in itertools.product(*(values for _, values in own_axes)):
            point_data = json.loads(json.dumps(data))
            point_parameters = dict(parameters)
            point_labels = list(labels)
            for (path, _), value in zip(own_axes, values, strict=True):
                where = f"{loaded.locate(f'matrix.{path}')}: matrix."
                prefix = where + printable(path)
                _apply(
                    point_data, {run_path(path): value}, prefix, loaded, f"matrix.{path}", selection
                )
                point_parameters[path] = value
                point_labels.append(f"{path.split('.')[-1]}={_label(value)}")
            run_id = "-".join(point_labels) or "nominal"
            _check_rates(loaded, point_data, run_id)
            judged = _judged_by(loaded, base["criteria"], point_parameters, point_data, run_id)
            _check_windows(loaded, point_data, judged, run_id)
            point_data["criteria"] = [k for _, k in judged]
            used.update(i for i, _ in judged)
            point_words = id_words(run_id)
            draws = c.monte_carlo.runs if c.monte_carlo else 1
            for draw in range(draws):
                run = json.loads(json.dumps(point_data))
                run_parameters = dict(point_parameters)
                rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([c.seed, draw])))
                run_labels = [*point_labels, f"mc{draw:04d}"] if c.monte_carlo else point_labels
                run_id = "-".join(run_labels) or "nominal"
                if dispersions:
                    drawn = _dispersed(loaded, run, selection, rng, run_id)
                    reached.update(drawn)
                    run_parameters.update(drawn)
                own = np.random.Generator(
                    np.random.PCG64(np.random.SeedSequence([c.seed, draw, *point_words]))
                )
                seed = int(own.integers(0, 2**62))
                run["seed"] = seed
                _with_baselines(loaded, run, run_id)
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
    if c.measured:
        from qualify.measured.run import measured_runs  # it builds on this module

        for spec in measured_runs(loaded, base, len(specs)):
            specs.append(spec)
            judging = {k["id"] for k in spec.data["criteria"]}
            used.update(i for i, k in enumerate(c.criteria) if k.id in judging)
    for field, paths in (
        ("matrix", [p for p, _ in axes]),
        ("monte_carlo.dispersions", dispersions),
    ):
        for path in paths:
            if path not in reached:
                part = part_of(path)
                what = f"{part[0]} {part[1]!r}" if part[1] else f"a {part[0]}"
                raise CampaignError(
                    f"{loaded.locate(f'{field}.{path}')}: {field}.{printable(path)}: "
                    f"no run of this campaign has {what}"
                )
    for i, k in enumerate(c.criteria):
        if i not in used:
            raise CampaignError(
                f"{loaded.locate(f'criteria[{i}].applies_to')}: criteria[{i}].applies_to: "
                f"{k.id} judges no run of the matrix"
            )
    ids = [s.id for s in specs]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise CampaignError(
            f"{loaded.locate('matrix')}: matrix: run ids repeat: {', '.join(twice[:3])}"
        )
    return specs
