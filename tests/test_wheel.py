"""The wheel as a user installs it: built, installed in a fresh venv, run from another folder.

The wheel is built from a copy of the source tree (no stale build/ folder), without build
isolation (no download). The fresh venv sees the project venv's dependencies through a
plain path in a .pth file (which runs none of that folder's .pth files, so the editable
qualify stays out) and gets qualify from the wheel alone.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOT_SOURCE = (".git", ".venv", "build", "reports", "bench", "test-artifacts", "*.egg-info")
NOT_SOURCE += ("__pycache__", ".pytest_cache", ".ruff_cache")

PIP = [sys.executable, "-m", "pip", "--quiet", "--disable-pip-version-check"]

pytestmark = pytest.mark.slow


def _run(command: list[str], cwd: Path) -> str:
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    assert done.returncode == 0, f"{' '.join(command)}: {done.returncode}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the source tree."""
    base = tmp_path_factory.mktemp("wheel")
    source = base / "source"
    shutil.copytree(ROOT, source, symlinks=True, ignore=shutil.ignore_patterns(*NOT_SOURCE))
    _run([*PIP, "wheel", "--no-deps", "--no-build-isolation", "-w", str(base), "."], source)
    (built,) = base.glob("qualify-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path) -> Path:
    """The bin/ folder of a fresh venv with qualify installed from the wheel alone."""
    venv = wheel.parent / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], wheel.parent)
    python = venv / "bin" / "python"
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = Path(_run([str(python), "-c", purelib], wheel.parent).strip())
    (site / "project_dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    _run([*PIP, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)], venv)
    return venv / "bin"


def test_the_wheel_carries_every_shipped_file(wheel: Path) -> None:
    inside = set(zipfile.ZipFile(wheel).namelist())
    for folder in ("campaigns", "rigs", "profiles", "logs", "tables", "templates", "schema"):
        files = sorted(p.name for p in (ROOT / folder).iterdir() if p.is_file())
        assert files and all(f"qualify/_data/{folder}/{name}" in inside for name in files)


def test_installed_wheel_lists_runs_and_reports(installed: Path, tmp_path: Path) -> None:
    code = "import qualify; print(qualify.__file__)"
    where = _run([str(installed / "python"), "-c", code], tmp_path)
    assert Path(where).is_relative_to(installed.parent) and not Path(where).is_relative_to(ROOT)
    qualify = str(installed / "qualify")
    listed = _run([qualify, "list"], tmp_path).splitlines()
    names = [line.split(" (")[1].split(")")[0] for line in listed]
    assert names == sorted(p.name for p in (ROOT / "campaigns").glob("*.yaml"))
    every = [line.split(" (")[0] for line in listed]
    validated = _run([qualify, "validate", *every], tmp_path)  # rig, profile, table paths hold
    assert validated.count(": ok, ") == len(every)
    _run([qualify, "run", "case-study", "--jobs", "1", "--out", "out"], tmp_path)
    folder = tmp_path / "out" / "case-study"
    assert json.loads((folder / "results.json").read_text())["verdict"] == "pass"
    (folder / "index.html").unlink()
    assert "report written to" in _run([qualify, "report", "out/case-study"], tmp_path)
    assert "case-study" in (folder / "index.html").read_text()
    _run([qualify, "init", "mine"], tmp_path)
    assert "ok, 1 run(s)" in _run([qualify, "validate", "mine.yaml"], tmp_path)
