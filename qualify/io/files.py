"""Atomic file writes (a reader sees the old file or the complete new one, never a part),
strict JSON and SHA-256."""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO

from qualify.errors import OutputError

_UMASK = os.umask(0)
os.umask(_UMASK)


def sha256_of(path: Path | str) -> str:
    """SHA-256 of a file's bytes (hex), read in blocks."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_entry(path: Path) -> dict[str, Any]:
    """Size and SHA-256 of a file, for the artifact manifest."""
    return {"size": path.stat().st_size, "sha256": sha256_of(path)}


def atomic_write(path: Path, write: Callable[[BinaryIO], None], durable: bool = True) -> None:
    """Write via ``write(handle)`` into a temporary file beside ``path``, then rename it.

    A reader, or a process killed mid-write, sees the old file or the complete
    new one. ``durable`` also flushes it to the disk before the rename, so
    that this holds across an operating-system crash or power loss; without
    it (a run's files, which resume checks against the sizes and hashes in
    the run's result.json) a crash may leave it empty or short.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # as a plain open() would create it
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            if durable:
                handle.flush()
                os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary name beside ``path`` for a writer that takes a file name rather than a
    handle (the Rerun SDK): renamed to ``path`` when the block ends, removed if it fails."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: Path, data: Any, durable: bool = True) -> None:
    """Strict JSON (no NaN or Infinity) with sorted keys, written atomically
    (see :func:`atomic_write`) in the layout of :func:`json_text`."""
    text = json_text(data)
    atomic_write(path, lambda handle: handle.write(text.encode()), durable)


def json_text(data: Any) -> str:
    """Strict JSON with sorted keys: an object one field a line, a list-valued field one
    item a line (a run a line in results.json, a criterion a line in result.json).

    Each line comes from json's C encoder (an ``indent`` selects its pure-Python one, which
    took 2 ms a run file and seconds for the results of 10,000 runs).
    """
    if not (isinstance(data, dict) and data and all(isinstance(key, str) for key in data)):
        return _strict(data) + "\n"
    fields = []
    for key in sorted(data):
        value = data[key]
        if isinstance(value, list) and value:
            text = "[\n  " + ",\n  ".join(_strict(item) for item in value) + "\n ]"
        else:
            text = _strict(value)
        fields.append(f" {_strict(key)}: {text}")
    return "{\n" + ",\n".join(fields) + "\n}\n"


def _strict(value: Any) -> str:
    return json.dumps(value, sort_keys=True, allow_nan=False)


def matches_entry(path: Path, entry: dict[str, Any]) -> bool:
    """Whether the file at ``path`` is the one :func:`file_entry` described."""
    try:
        return path.stat().st_size == entry["size"] and sha256_of(path) == entry["sha256"]
    except (OSError, KeyError, TypeError):  # no such file, or an entry of another shape
        return False


def finite_number(value: Any) -> float | None:
    """A JSON value as a float when it is a finite number, else None (None, a string, a
    flag: a boolean is not a number here; strict JSON holds no NaN or Infinity)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def read_json(path: Path) -> Any:
    """The JSON document at path."""
    return json.loads(path.read_text(encoding="utf-8"))


def verified_run_file(run_dir: Path, record: dict[str, Any], name: str) -> Path | None:
    """A run's file as its record lists it (None if the run has none), after checking its
    size and SHA-256: a damaged or replaced file is refused, never shown as the run's."""
    entry = record.get("files", {}).get(name)
    if entry is None:
        return None
    path = run_dir / name
    if not matches_entry(path, entry):
        raise OutputError(
            f"{path}: missing, or its size or SHA-256 is not what the run's result.json "
            "recorded; run the campaign again with qualify run --resume (it runs damaged "
            "runs again)"
        )
    return path
