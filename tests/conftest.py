"""Fixtures shared across test modules."""

from __future__ import annotations

from pathlib import Path

import pytest

from qualify.cli import main
from qualify.run.worker import LeanRuns
from tests.campaign_files import SHIPPED


@pytest.fixture(autouse=True, scope="module")
def fresh_lean_tally() -> None:
    """Each module's runs start from a fresh tally of the runs that recorded the tracking
    signals alone (``qualify.run.worker.LeanRuns``, process-wide, inherited by forked
    workers): one module's failing runs must not decide what another's runs record."""
    LeanRuns.runs = LeanRuns.again = 0


@pytest.fixture(scope="session")
def shipped_results(tmp_path_factory) -> Path:
    """Every shipped campaign, run once for the whole session with ``qualify run`` (no
    recordings: neither the pages nor judge need them). Read it; copy it to change it."""
    out = tmp_path_factory.mktemp("shipped")
    argv = ["run", *map(str, SHIPPED), "--out", str(out), "--jobs", "2", "--no-rerun"]
    assert main([*argv, "--exit-zero"]) == 0
    return out
