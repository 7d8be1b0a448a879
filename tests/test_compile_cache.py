"""The compiled kernel's disk cache is keyed by the sources compiled code can depend on:
an edit there gives a fresh cache, an edit elsewhere keeps the compiled kernel."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import qualify
from qualify._compile_cache import compiled_sources, source_hash

PACKAGE = Path(qualify.__file__).resolve().parent


@pytest.fixture
def copy(tmp_path: Path) -> Path:
    shutil.copytree(PACKAGE, tmp_path / "qualify", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path / "qualify"


def test_the_kernel_and_what_it_imports_are_keyed(copy: Path) -> None:
    keyed = {str(p.relative_to(copy)) for p in compiled_sources(copy)}
    for module in (
        "sim/kernel.py",
        "sim/measure.py",
        "control/dispatch.py",
        "numerics.py",
        "rig/params.py",
        "rig/plant.py",
        "control/interface.py",
        "kinds.py",
    ):
        assert module in keyed
    for module in ("sinks/report.py", "campaign/schema.py", "cli.py", "run/judge.py"):
        assert module not in keyed


@pytest.mark.parametrize(
    ("module", "changes"),
    [
        ("numerics.py", True),  # compiled helpers
        ("rig/params.py", True),  # imported by compiled modules: its constants may be baked in
        ("control/interface.py", True),  # the measurement vector's layout
        ("sinks/report.py", False),
        ("campaign/expand.py", False),
        ("evaluate/statistics.py", False),
    ],
)
def test_an_edit_changes_the_key_only_where_compiled_code_can_see_it(
    copy: Path, module: str, changes: bool
) -> None:
    before = source_hash(copy)
    with (copy / module).open("a") as handle:
        handle.write("\n# an edit\n")
    assert (source_hash(copy) != before) == changes
