"""A run's Parquet files: one column set per file kind, and metadata that identifies them.

``signals.parquet`` holds the rig's signals (:data:`qualify.sim.signals.SIGNAL_NAMES`)
and the flight conditions (:data:`qualify.sim.signals.FLIGHT_NAMES`, NaN in a run
that has none), the same columns for every run of every campaign, so a glob over a
campaign's runs reads as one table (DuckDB ``read_parquet('runs/*/signals.parquet')``,
Polars ``scan_parquet``). The controller's diagnostics (the ``ctrl_*``
columns, which differ between controllers) go to ``controller.parquet``
beside it, with ``time_s`` to join on; a controller without diagnostics
(open loop) writes none. A recorded profile's extra channels (``columns.extra``)
go to ``profile.parquet`` the same way.

Every file carries key-value metadata (``qualify.*`` keys, strings; see
:func:`file_metadata`): the campaign, the run, the rates, each column's unit
as a JSON map, the qualify version and :data:`FORMAT_VERSION`, so a file
copied out of its folder still says what it is.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from qualify import __version__
from qualify.io.files import atomic_write
from qualify.sim.signals import FLIGHT_NAMES, FLIGHT_SIGNALS, SIGNALS

SIGNALS_FILE = "signals.parquet"
CONTROLLER_FILE = "controller.parquet"
PROFILE_FILE = "profile.parquet"  # a recorded profile's extra channels (columns.extra)
BASELINE_FILE = "baseline.parquet"
CONTROLLER_PREFIX = "ctrl_"
FORMAT_VERSION = "3"  # 2: no flight-condition columns; 1: with the ctrl_* columns, no metadata
PREFIX = "qualify."

# a column's unit from the suffix of its name, longest first; flags are 0 or 1
_SUFFIXES = (
    ("_rad_s2", "rad/s^2"),
    ("_Nm_s2", "Nm/s^2"),
    ("_rad_s", "rad/s"),
    ("_Nm_s", "Nm/s"),
    ("_m_s", "m/s"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_Nm", "Nm"),
    ("_Hz", "Hz"),
    ("_Pa", "Pa"),
    ("_pct", "%"),
    ("_V", "V"),
    ("_A", "A"),
    ("_s", "s"),
    ("_m", "m"),
)
_DIMENSIONLESS = ("current_limited", "voltage_limited", "mach", "hinge_moment_coeff")
_DESCRIPTIONS = dict(SIGNALS + FLIGHT_SIGNALS)


def column_unit(name: str) -> str:
    """The unit a column's name carries (``"1"`` for a 0/1 flag, a Mach number or a
    coefficient, ``""`` when it names none)."""
    if name in _DIMENSIONLESS:
        return "1"
    return next((unit for suffix, unit in _SUFFIXES if name.endswith(suffix)), "")


def controller_columns(columns: list[str] | pd.Index) -> list[str]:
    """The controller's diagnostics among a signal table's columns."""
    return [c for c in columns if c.startswith(CONTROLLER_PREFIX)]


def file_metadata(
    kind: str,
    campaign: str,
    spec: dict[str, Any],
    columns: list[str],
    storage_rate_Hz: float,
) -> dict[str, str]:
    """The ``qualify.*`` key-value metadata of one of a run's Parquet files."""
    data = spec["data"]
    controller = data.get("controller") or {}
    return {
        f"{PREFIX}format_version": FORMAT_VERSION,
        f"{PREFIX}version": __version__,
        f"{PREFIX}file": kind,
        f"{PREFIX}campaign": campaign,
        f"{PREFIX}run_id": spec["id"],
        f"{PREFIX}run_index": str(spec["index"]),
        f"{PREFIX}seed": str(spec["seed"]),
        f"{PREFIX}controller": str(controller.get("type", "")),
        f"{PREFIX}control_rate_Hz": f"{data['simulation']['control_rate_Hz']:g}",
        f"{PREFIX}storage_rate_Hz": f"{storage_rate_Hz:g}",
        f"{PREFIX}units": json.dumps({c: column_unit(c) for c in columns}),
        f"{PREFIX}descriptions": json.dumps(
            {c: _DESCRIPTIONS[c] for c in columns if c in _DESCRIPTIONS}
        ),
    }


def write_parquet(
    path: Path,
    frame: pd.DataFrame | Mapping[str, np.ndarray],
    metadata: dict[str, str] | None = None,
    every: int = 1,
) -> None:
    """Every ``every``-th row of ``frame`` (a table, or columns by name) as LZ4 Parquet, with
    ``metadata``; the Arrow table is built from the columns directly, not through pandas.

    Floats are stored byte-stream split (their bytes grouped by significance:
    1.18 against 1.49 MB for a 10 s run at 1 kHz, and read back in half the
    time), without dictionary encoding (it only slows float columns). After
    the split, LZ4 packs them within 1.3 % of zstd and writes them in two
    thirds of the time (5.2 against 8.2 ms; read back 3.9 against 5.2 ms).
    """
    names = frame.columns if isinstance(frame, pd.DataFrame) else list(frame)
    table = pa.table({name: np.asarray(frame[name])[::every] for name in names})
    if metadata:
        table = table.replace_schema_metadata(metadata)
    options = {"compression": "lz4", "use_dictionary": False, "use_byte_stream_split": True}
    atomic_write(path, lambda handle: pq.write_table(table, handle, **options), durable=False)


def write_run_signals(
    directory: Path,
    signals: pd.DataFrame,
    campaign: str,
    spec: dict[str, Any],
    every: int,
    flight: Mapping[str, np.ndarray] | None = None,
) -> None:
    """``signals.parquet`` (the rig's signals, then the flight conditions: ``flight``'s, NaN
    where it has none) and, when the controller has diagnostics, ``controller.parquet``
    (``time_s`` and the ``ctrl_*`` columns), every ``every``-th row."""
    rate = spec["data"]["simulation"]["control_rate_Hz"] / every
    diagnostics = controller_columns(signals.columns)
    rig = [c for c in signals.columns if c not in diagnostics]
    columns = {name: signals[name].to_numpy() for name in rig}
    for name in FLIGHT_NAMES:
        given = (flight or {}).get(name)
        columns[name] = np.full(len(signals), np.nan) if given is None else given
    write_parquet(
        directory / SIGNALS_FILE,
        columns,
        file_metadata("signals", campaign, spec, list(columns), rate),
        every,
    )
    if diagnostics:
        columns = ["time_s", *diagnostics]
        write_parquet(
            directory / CONTROLLER_FILE,
            signals[columns],
            file_metadata("controller", campaign, spec, columns, rate),
            every,
        )


def write_profile_channels(
    directory: Path,
    time_s: np.ndarray,
    channels: Mapping[str, np.ndarray],
    campaign: str,
    spec: dict[str, Any],
    every: int,
) -> None:
    """``profile.parquet``: ``time_s`` and a recorded profile's extra channels (named as in
    its ``columns.extra``, in the file's own units), every ``every``-th row."""
    rate = spec["data"]["simulation"]["control_rate_Hz"] / every
    columns = {"time_s": time_s, **channels}
    metadata = file_metadata("profile", campaign, spec, list(columns), rate)
    write_parquet(directory / PROFILE_FILE, columns, metadata, every)


def read_metadata(path: Path) -> dict[str, Any]:
    """A file's ``qualify.*`` metadata without the prefix, the JSON maps decoded
    (empty for files written before the metadata)."""
    raw = pq.read_schema(path).metadata or {}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        name = key.decode()
        if name.startswith(PREFIX):
            name = name.removeprefix(PREFIX)
            text = value.decode()
            out[name] = json.loads(text) if name in ("units", "descriptions") else text
    return out


def is_current(path: Path) -> bool:
    """Whether a stored signals file has this version's layout."""
    try:
        return read_metadata(path).get("format_version") == FORMAT_VERSION
    except (OSError, pa.ArrowException):
        return False


def read_run_signals(run_dir: Path) -> pd.DataFrame:
    """A run's stored signals with its controller's diagnostics joined back (the table
    the simulation returned, at the storage rate)."""
    signals = pd.read_parquet(run_dir / SIGNALS_FILE)
    if (run_dir / CONTROLLER_FILE).is_file():
        controller = pd.read_parquet(run_dir / CONTROLLER_FILE)
        signals = pd.concat([signals, controller.drop(columns="time_s")], axis=1)
    return signals
