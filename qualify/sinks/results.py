"""``results.json``: the campaign's verdict, provenance and every run's criteria."""

from __future__ import annotations

import datetime as dt
import functools
import hashlib
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

from qualify import __version__
from qualify.errors import OutputError
from qualify.io.files import read_json, write_json
from qualify.plugins import loaded_plugins

RUN_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.=-]*")  # what expand makes; never a path
RESULTS_FORMAT = 2  # of results.json; readers refuse another with a clear message
_PACKAGES = ("numpy", "scipy", "numba", "pandas", "pydantic", "pyarrow", "rerun-sdk")
_NUMERIC_PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "pandas", "pyarrow")


def _git(folder: Path, *args: str) -> str:
    result = subprocess.run(
        ["git", *args], cwd=folder, capture_output=True, text=True, check=True, timeout=5
    )
    return result.stdout.strip()


def git_commit(folder: Path) -> str | None:
    """The git commit of the folder's repository, if it is one (and 'dirty' if modified)."""
    try:
        commit = _git(folder, "rev-parse", "HEAD")
        dirty = _git(folder, "status", "--porcelain")
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{commit}-dirty" if dirty else commit


def _version(package: str) -> str | None:
    """The installed version of ``package`` (None if it is not installed)."""
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def sources_sha256(root: Path) -> str:
    """SHA-256 of the Python sources under ``root`` (each file's path, size and bytes, in
    path order; hidden files left out) and of the versions of Python and of the numerical
    libraries."""
    from qualify._compile_cache import package_sources  # imports numba: only when hashing

    digest = hashlib.sha256(f"python {platform.python_version()}\n".encode())
    for name in _NUMERIC_PACKAGES:
        digest.update(f"{name} {_version(name)}\n".encode())
    for path in package_sources(root):
        source = path.read_bytes()
        digest.update(f"{path.relative_to(root).as_posix()} {len(source)}\n".encode())
        digest.update(source)
    return digest.hexdigest()


@functools.cache
def code_sha256() -> str:
    """SHA-256 of the qualify code that simulates and judges a run in this process: the
    package's Python sources and the versions of Python and of the numerical libraries
    (:func:`sources_sha256`; plug-ins are named apart, in ``plugins``). ``--resume`` keeps
    only runs simulated under the same code, so a campaign never mixes the numbers of two
    versions of qualify."""
    return sources_sha256(Path(__file__).resolve().parent.parent)


def provenance(campaign_file: Path, sha256: str, seed: int) -> dict[str, Any]:
    """Where the results come from: campaign file and hash, software versions and the
    plug-ins loaded (``qualify --plugin``: module, file, SHA-256), date, seed;
    ``code_sha256`` (:func:`code_sha256`); ``simulated_under`` the campaign hash, date,
    version and code the runs were simulated with (the same until ``qualify judge``
    re-judges them) and ``judgements`` the re-judgements since (none yet)."""
    versions = {name: _version(name) for name in _PACKAGES}
    date = now_utc()
    return {
        "campaign_file": str(campaign_file),
        "campaign_sha256": sha256,
        "qualify_version": __version__,
        "git_commit": git_commit(Path(__file__).resolve().parent),
        "code_sha256": code_sha256(),
        "python": platform.python_version(),
        "packages": versions,
        "date_utc": date,
        "seed": seed,
        "plugins": loaded_plugins(),
        "simulated_under": {
            "campaign_sha256": sha256,
            "date_utc": date,
            "qualify_version": __version__,
            "code_sha256": code_sha256(),
        },
        "judgements": [],
    }


def now_utc() -> str:
    """The current time in UTC, ISO 8601 to the second."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def write_results(path: Path, document: dict[str, Any]) -> None:
    """Write ``results.json`` atomically."""
    write_json(path, document)


def read_results(path: Path) -> dict[str, Any]:
    """A campaign's ``results.json``, checked to be in the format this qualify writes."""
    try:
        document = read_json(path)
    except FileNotFoundError:
        raise OutputError(
            f"{path.parent}: no results.json here; expected <out>/<campaign>"
        ) from None
    except (OSError, ValueError) as exc:
        raise OutputError(f"{path}: not a readable results document ({exc})") from None
    found = document.get("format_version", 1) if isinstance(document, dict) else None
    if found != RESULTS_FORMAT:
        raise OutputError(
            f"{path}: results format {found}, this qualify {__version__} reads format "
            f"{RESULTS_FORMAT}; run the campaign again with this version"
        )
    runs = document.get("runs")
    if not isinstance(runs, list) or not all(
        isinstance(r, dict) and isinstance(r.get("id"), str) and RUN_ID.fullmatch(r["id"])
        for r in runs
    ):
        raise OutputError(
            f"{path}: its runs are not what qualify writes (a run id that is not a folder "
            "name, or a record of another shape); the folder was edited: run the campaign "
            "again"
        )
    return document
