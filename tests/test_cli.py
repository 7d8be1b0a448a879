"""The command line's small commands and its usage errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from qualify import __version__
from qualify.cli import main

ROOT = Path(__file__).resolve().parent.parent


def test_list_names_every_shipped_campaign(capsys) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    shipped = sorted(p.name for p in (ROOT / "campaigns").glob("*.yaml"))
    assert [line.split(":")[0].removeprefix("campaigns/") for line in lines] == shipped
    assert all(len(line.split(": ", 1)[1]) > 20 for line in lines)  # a description each


def test_demo_prints_its_numbers(capsys) -> None:
    assert main(["demo", "--duration-s", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "surplus torque, peak" in out and "energy balance residual" in out


def test_usage_errors_exit_2(capsys, tmp_path: Path) -> None:
    assert main(["run", str(ROOT / "campaigns" / "case_study.yaml"), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml: campaign file not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["frobnicate"])
    assert exit_info.value.code == 2  # argparse's usage error


def test_version(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"qualify {__version__}"
