"""``results.json``: the campaign's verdict, provenance and every run's criteria."""

from __future__ import annotations

import datetime as dt
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

from qualify import __version__
from qualify.sinks.files import write_json

_PACKAGES = ("numpy", "scipy", "numba", "pandas", "pydantic", "pyarrow", "rerun-sdk")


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


def provenance(campaign_file: Path, sha256: str, seed: int) -> dict[str, Any]:
    """Where the results come from: campaign file and hash, software versions, date, seed."""
    versions = {}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "campaign_file": str(campaign_file),
        "campaign_sha256": sha256,
        "qualify_version": __version__,
        "git_commit": git_commit(Path(__file__).resolve().parent),
        "python": platform.python_version(),
        "packages": versions,
        "date_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "seed": seed,
    }


def write_results(path: Path, document: dict[str, Any]) -> None:
    """Write ``results.json`` atomically."""
    write_json(path, document)
