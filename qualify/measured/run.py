"""Measured runs: the campaign's logs expanded into run specifications, read, judged.

A measured run's specification is a simulated run's (rig, actuator,
simulation, criteria, seed, the controller the rig ran) with a ``measured``
entry naming its log file and mapping; ``profile``, ``load`` and
``torque_reference`` are null. Its run id is ``<name>-<file stem>``, its
parameters ``measured: <name>`` and ``log: <file name>`` (what ``applies_to``
selects). It is stored at the control rate, so ``qualify judge`` re-judges it
on its stored signals, never by simulating.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from qualify.campaign.expand import (
    RunSpec,
    _label,
    _selects,
    _with_baselines,
    criteria_digest,
    id_words,
    inputs_digest,
)
from qualify.campaign.loader import CampaignError, LoadedCampaign
from qualify.evaluate.criteria import ERROR, CriterionResult, evaluate
from qualify.evaluate.metrics import METRICS, RunContext
from qualify.io.files import file_entry
from qualify.measured.files import log_files
from qualify.measured.log import read_log
from qualify.measured.model import model_check
from qualify.measured.spec import MeasuredSpec
from qualify.profiles.readers import ProfileError, format_of, read_table
from qualify.rig import Rig
from qualify.sim import SimOptions
from qualify.sim.signals import SIGNALS
from qualify.validation import did_you_mean

MEASURED_STREAM = 2**32  # seeds: SeedSequence([seed, MEASURED_STREAM, *id_words(run id)])
_DESCRIPTIONS = dict(SIGNALS)


def _controller(loaded: LoadedCampaign, name: str, spec: MeasuredSpec) -> str:
    names = list(loaded.campaign.controllers)
    field = f"measured.{name}.controller"
    if spec.controller is None:
        if len(names) > 1 and spec.model_check:
            raise CampaignError(
                f"{loaded.locate(f'measured.{name}')}: {field}: required with model_check "
                f"when the campaign has several controllers ({', '.join(names)})"
            )
        return names[0]
    if spec.controller not in names:
        raise CampaignError(
            f"{loaded.locate(field)}: {field}: no controller named {spec.controller!r}"
            f"{did_you_mean(spec.controller, names)} (defined: {', '.join(names)})"
        )
    return spec.controller


def _mapped_columns_exist(
    loaded: LoadedCampaign, name: str, spec: MeasuredSpec, files: list[Path]
) -> None:
    """A mapped column that no log of the entry has is the campaign's mistake, refused like
    any bad field (exit 2, at ``validate``); one that only some logs lack makes those runs
    errors when their log is read, as does a log that cannot be read at all."""
    mapped = spec.columns.mapped()
    seen: list[str] = []
    word = "column"
    for file in files:
        kind = format_of(file, spec.format)
        if kind is None:
            continue  # its run names what is wrong with it, as for an unreadable log
        try:
            table = read_table(file, kind, spec.csv, spec.tdms.group if spec.tdms else None)
        except ProfileError:
            continue
        try:
            seen.extend(n for n in table.names if n not in seen)
            word = "channel" if kind in ("tdms", "mdf4") else "column"
        finally:
            table.close()
        if set(mapped.values()) <= set(seen):
            return
    if not seen:
        return
    for quantity, column in mapped.items():
        if column not in seen:
            field = f"measured.{name}.columns.{quantity}"
            raise CampaignError(
                f"{loaded.locate(field)}: {field}: no log of {spec.file!r} has a {word} "
                f"{column!r}{did_you_mean(column, seen)}; their {word}s: {', '.join(seen)}"
            )


def measured_runs(loaded: LoadedCampaign, base: dict[str, Any], first: int) -> list[RunSpec]:
    """The campaign's measured runs, numbered from ``first``, in ``measured`` order and
    each entry's files sorted by path; ``base`` is the data every run shares."""
    c = loaded.campaign
    specs: list[RunSpec] = []
    for name, spec in c.measured.items():
        controller = _controller(loaded, name, spec)
        files = log_files(loaded, name, spec)
        _mapped_columns_exist(loaded, name, spec, files)
        for file in files:
            parameters = {"measured": name, "log": file.name}
            data = json.loads(json.dumps(base))
            data["simulation"]["storage_rate_Hz"] = None  # judge re-reads it at full rate
            data.update(
                measured={**spec.model_dump(mode="json"), "name": name, "file": str(file)},
                controller=c.controllers[controller].model_dump(mode="json"),
                profile=None,
                load=None,
                torque_reference=None,
            )
            data["criteria"] = [
                k
                for k, criterion in zip(data["criteria"], c.criteria, strict=True)
                if _selects(criterion.applies_to, parameters)
            ]
            run_id = f"{_label(name)}-{_label(file.stem)}"
            stream = np.random.SeedSequence([c.seed, MEASURED_STREAM, *id_words(run_id)])
            data["seed"] = int(np.random.Generator(np.random.PCG64(stream)).integers(0, 2**62))
            _with_baselines(loaded, data, run_id)
            specs.append(
                RunSpec(
                    id=run_id,
                    index=first + len(specs),
                    seed=data["seed"],
                    parameters=parameters,
                    data=data,
                    inputs_sha256=inputs_digest(data),
                    criteria_sha256=criteria_digest(data),
                )
            )
    return specs


def read_measured(
    data: dict[str, Any], rig: Rig, controller: Any, options: SimOptions
) -> tuple[pd.DataFrame, dict[str, np.ndarray], dict[str, Any], pd.DataFrame | None]:
    """A measured run's signals and flight columns from its log, what the run record says
    about it (its ``measured`` entry: size, SHA-256, channels, warnings, model check), and
    the model's signals when it has a model check."""
    spec = MeasuredSpec.model_validate({k: v for k, v in data["measured"].items() if k != "name"})
    file = Path(data["measured"]["file"])
    log = read_log(spec, file, rig, options.control_rate_Hz)
    summary: dict[str, Any] = {
        **file_entry(file),
        "channels": log.channels,
        "start_s": log.start_s,
        "warnings": log.warnings,
    }
    model = None
    if spec.model_check:
        summary["model_check"], model = model_check(
            rig, controller, data["actuator"], log.signals, options
        )
    return log.signals, log.flight, summary, model


def judge_measured(
    criterion: dict[str, Any], signals: pd.DataFrame, context: RunContext
) -> dict[str, Any]:
    """One criterion on a measured run: the metric sees only the columns the log gave (a
    signal the log lacks is NaN throughout), and one that reads another is an error naming
    it, never a value."""
    missing = [c for c in signals.columns if c != "time_s" and signals[c].isna().all()]
    given = signals.drop(columns=missing)
    try:
        result = evaluate(
            criterion["id"],
            criterion["metric"],
            criterion["limit"],
            criterion["start_s"],
            criterion["end_s"],
            given,
            context,
            criterion["reading"],
        )
    except (KeyError, AttributeError) as exc:
        column = exc.args[0] if isinstance(exc, KeyError) else getattr(exc, "name", None)
        if column not in missing:
            raise
        what = _DESCRIPTIONS.get(column, column)
        true = " (reading: true judges the model's true values, which a log has not)"
        reason = (
            f"needs {column} ({what}), which the log does not give"
            f"{true if criterion['reading'] == 'true' else ''}"
        )
        result = CriterionResult(
            criterion["id"],
            criterion["metric"],
            METRICS[criterion["metric"]].unit,
            criterion["limit"],
            None,
            None,
            ERROR,
            message=reason,
            reading=criterion["reading"],
        )
    return result.as_dict()
