"""The files a recorded profile is read from: CSV, Parquet, NI TDMS and ASAM MDF4.

Each reader returns a :class:`Table`: the file's columns (CSV, Parquet) or
channels (TDMS, MDF4) by name, as floats, with what a message needs to point
at a sample (``file:line`` for CSV, ``file: row n`` otherwise), the unit the
file declares for a channel (TDMS ``unit_string``, MDF4 channel unit) and,
for channels that carry their own time stamps (MDF4 masters, TDMS waveform
timing), those time stamps in seconds. What the columns mean (the mapping,
units, checks, resampling) is :mod:`qualify.profiles.recorded`'s business.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import pandas as pd

from qualify.errors import QualifyError
from qualify.io.tables import MAX_TABLE_BYTES, cell_text

if TYPE_CHECKING:
    from qualify.profiles.recorded import CsvOptions

Format = Literal["csv", "parquet", "tdms", "mdf4"]
SUFFIXES: dict[str, Format] = {
    ".csv": "csv",
    ".txt": "csv",
    ".tsv": "csv",
    ".parquet": "parquet",
    ".pq": "parquet",
    ".tdms": "tdms",
    ".mf4": "mdf4",
    ".mdf": "mdf4",
}
FORMAT_NAMES = {"csv": "CSV", "parquet": "Parquet", "tdms": "TDMS", "mdf4": "MDF4"}


class ProfileError(QualifyError):
    """A recorded profile file is missing or malformed."""


def format_of(file: Path, given: Format | None) -> Format | None:
    """The file's format: the one given, else from its suffix (None when it tells none)."""
    return given if given is not None else SUFFIXES.get(Path(file).suffix.lower())


@dataclass(frozen=True)
class Column:
    """One column or channel: values as floats (NaN where a cell is not a number)."""

    values: np.ndarray
    text: Callable[[int], str]  # sample i as the file holds it, for a message
    time_s: np.ndarray | None = None  # its own time stamps [s], or None: the table's time column
    unit: str | None = None  # the unit the file declares for it, if any


@dataclass(frozen=True)
class Table:
    """A file's columns (or channels) by name, in file order."""

    path: Path
    kind: Format
    columns: dict[str, Callable[[], Column]]  # read on demand: a file may hold many
    where: Callable[[int], str]  # ``file:line`` or ``file: row n`` of sample i
    own_time: bool = False  # every channel carries its own time stamps (MDF4)
    close: Callable[[], None] = lambda: None  # release the file once its columns are read

    @property
    def names(self) -> list[str]:
        """The columns present, in file order."""
        return list(self.columns)


def _check_file(path: Path, what: str) -> None:
    if not path.is_file():
        raise ProfileError(f"{path}: profile file not found")
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise ProfileError(
            f"{path}: {size / 1e9:.1f} GB, more than the 1.1 GB a profile file may have"
        )
    if size == 0:
        raise ProfileError(f"{path}: empty; expected a {what} profile file")


def read_table(path: Path, kind: Format, options: CsvOptions | None, group: str | None) -> Table:
    """The file at ``path`` read as ``kind``; raises :class:`ProfileError` naming the file."""
    _check_file(path, FORMAT_NAMES[kind])
    try:
        if kind == "csv":
            return _read_csv(path, options)
        if kind == "parquet":
            return _read_parquet(path)
        if kind == "tdms":
            return _read_tdms(path, group)
        return _read_mdf(path)
    except OSError as exc:
        raise ProfileError(f"{path}: cannot read it ({exc.strerror or exc})") from None


# ----------------------------------------------------------------------------- CSV


def _numbers(cells: pd.Series, decimal: str) -> np.ndarray:
    text = cells.str.strip()
    if decimal != ".":
        text = text.str.replace(decimal, ".", regex=False)
    return pd.to_numeric(text, errors="coerce").to_numpy(dtype=float)


def _read_csv(path: Path, options: CsvOptions | None) -> Table:
    from qualify.profiles.recorded import CsvOptions

    options = options or CsvOptions()
    try:
        text = path.read_bytes().decode("utf-8-sig")  # Excel writes a byte-order mark
    except UnicodeDecodeError:
        raise ProfileError(f"{path}: not a UTF-8 text file; expected a CSV profile file") from None
    lines = text.splitlines()
    comment = options.comment

    def skipped(line: str) -> bool:
        stripped = line.strip()
        return not stripped or (comment is not None and stripped.startswith(comment))

    numbers = [i for i in range(options.skip_lines, len(lines)) if not skipped(lines[i])]
    if not numbers:
        raise ProfileError(f"{path}: no header row; expected a header row, then one per sample")
    header = numbers[0]
    data = numbers[2:] if options.units_row else numbers[1:]
    if not data:
        raise ProfileError(f"{path}: a header row but no data rows")
    names = next(csv.reader([lines[header]], delimiter=options.delimiter))
    names = [name.strip() for name in names]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ProfileError(f"{path}:{header + 1}: column {repeated[0]!r} appears twice")
    if len(names) < 2:
        raise ProfileError(
            f"{path}:{header + 1}: one column {cell_text(names[0])} in the header row; "
            f"expected a time and a command column separated by {options.delimiter!r} "
            "(csv.delimiter)"
        )
    try:
        frame = pd.read_csv(
            io.StringIO("\n".join(lines[i] for i in data)),
            sep=options.delimiter,
            header=None,
            names=names,
            dtype=str,
            keep_default_na=False,
            skipinitialspace=True,
            quoting=csv.QUOTE_MINIMAL,
            engine="c",
        )
    except pd.errors.ParserError as exc:
        problem = str(exc).strip().splitlines()[-1].removeprefix("Error tokenizing data. ")
        match = re.search(r"line (\d+), saw (\d+)", problem)
        if match:
            line = data[int(match.group(1)) - 1] + 1
            raise ProfileError(
                f"{path}:{line}: {match.group(2)} fields, the header row has {len(names)}"
            ) from None
        raise ProfileError(f"{path}: not a CSV profile file: {problem}") from None
    if len(frame) != len(data):  # pandas joined or dropped lines (a quote left open)
        raise ProfileError(f"{path}: not a CSV profile file: a quoted field is not closed")

    def where(i: int) -> str:
        return f"{path}:{data[i] + 1}"

    def column(name: str) -> Callable[[], Column]:
        def read() -> Column:
            cells = frame[name]
            return Column(_numbers(cells, options.decimal), lambda i: cell_text(cells.iloc[i]))

        return read

    return Table(path, "csv", {name: column(name) for name in names}, where)


# ----------------------------------------------------------------------------- Parquet


def _read_parquet(path: Path) -> Table:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except pa.ArrowException as exc:
        problem = str(exc).strip().splitlines()[0]
        raise ProfileError(f"{path}: not a Parquet profile file: {problem}") from None
    if table.num_rows == 0:
        raise ProfileError(f"{path}: no rows")

    def column(name: str) -> Callable[[], Column]:
        def read() -> Column:
            data = table.column(name)
            kind = data.type
            if not (pa.types.is_integer(kind) or pa.types.is_floating(kind)):
                raise ProfileError(f"{path}: column {name!r} holds {kind}; expected numbers")
            values = data.cast(pa.float64()).to_numpy(zero_copy_only=False)
            values = np.where(np.isfinite(values), values, np.nan)  # nulls are NaN already

            def text(i: int) -> str:
                item = data[i].as_py()
                return "null" if item is None else cell_text(item)

            return Column(values, text)

        return read

    return Table(
        path,
        "parquet",
        {name: column(name) for name in table.column_names},
        lambda i: f"{path}: row {i + 1}",
    )


# ----------------------------------------------------------------------------- TDMS


def _read_tdms(path: Path, group: str | None) -> Table:
    from nptdms import TdmsFile

    with path.open("rb") as handle:
        if handle.read(4) != b"TDSm":  # every TDMS segment starts with its lead-in tag
            raise ProfileError(f"{path}: not a TDMS profile file (no TDMS lead-in)")
    try:
        tdms = TdmsFile.read(path)
    except Exception as exc:  # npTDMS raises ValueError, KeyError, struct.error, ...
        raise ProfileError(f"{path}: not a TDMS profile file: {exc}") from None
    groups = {g.name: g for g in tdms.groups()}
    if group is None:
        if len(groups) != 1:
            listed = ", ".join(repr(g) for g in groups) or "none"
            raise ProfileError(
                f"{path}: {len(groups)} channel groups ({listed}); name the one to read "
                "in tdms.group"
            )
        group = next(iter(groups))
    if group not in groups:
        listed = ", ".join(repr(g) for g in groups) or "none"
        raise ProfileError(f"{path}: no channel group {group!r}; its groups: {listed}")
    channels = {c.name: c for c in groups[group].channels()}

    def column(name: str) -> Callable[[], Column]:
        def read() -> Column:
            channel = channels[name]
            try:
                values = np.asarray(channel[:], dtype=float)
            except (TypeError, ValueError):
                raise ProfileError(
                    f"{path}: channel {name!r} of group {group!r} holds "
                    f"{channel.dtype}; expected numbers"
                ) from None
            try:
                time_s = np.asarray(channel.time_track(), dtype=float)
            except (KeyError, ValueError):
                time_s = None  # no waveform timing: the time column gives its times
            unit = channel.properties.get("unit_string")
            return Column(values, lambda i: cell_text(float(values[i])), time_s, unit)

        return read

    return Table(
        path,
        "tdms",
        {name: column(name) for name in channels},
        lambda i: f"{path}: group {group!r}, sample {i + 1}",
    )


# ----------------------------------------------------------------------------- MDF4


def _read_mdf(path: Path) -> Table:
    try:
        from asammdf import MDF
    except ImportError:
        raise ProfileError(
            f"{path}: reading MDF4 files needs the asammdf package: "
            "pip install 'qualify[mdf]' (or pip install asammdf)"
        ) from None
    try:
        mdf = MDF(path)
    except Exception as exc:  # asammdf raises MdfException, struct.error, ...
        raise ProfileError(f"{path}: not an MDF4 profile file: {exc}") from None
    masters = {mdf.groups[group].channels[index].name for group, index in mdf.masters_db.items()}
    names = [name for name in mdf.channels_db if name not in masters]

    def column(name: str) -> Callable[[], Column]:
        def read() -> Column:
            places = mdf.channels_db[name]
            if len(places) > 1:
                groups = ", ".join(str(group) for group, _ in places)
                raise ProfileError(
                    f"{path}: channel {name!r} is in {len(places)} channel groups ({groups}); "
                    "qualify reads a channel whose name is unique in the file"
                )
            signal = mdf.get(name, raw=False)
            try:
                values = np.asarray(signal.samples, dtype=float)
            except (TypeError, ValueError):
                raise ProfileError(
                    f"{path}: channel {name!r} holds {signal.samples.dtype}; expected numbers"
                ) from None
            time_s = np.asarray(signal.timestamps, dtype=float)
            return Column(
                values, lambda i: cell_text(float(values[i])), time_s, signal.unit or None
            )

        return read

    return Table(
        path,
        "mdf4",
        {name: column(name) for name in names},
        lambda i: f"{path}: sample {i + 1}",
        own_time=True,
        close=mdf.close,
    )
