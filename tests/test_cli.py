"""The command line's small commands, its usage errors, its start-up and Ctrl-C."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qualify import __version__
from qualify.cli import main
from qualify.shipped import CAMPAIGNS

ROOT = Path(__file__).resolve().parent.parent
QUALIFY = str(Path(sys.executable).with_name("qualify"))


def test_list_names_every_shipped_campaign(capsys) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    shipped = sorted(p.name for p in (ROOT / "campaigns").glob("*.yaml"))
    assert [line.split(" (")[1].split(")")[0] for line in lines] == shipped
    assert "case-study (case_study.yaml)" in [line.split(":")[0] for line in lines]
    assert all(len(line.split(": ", 1)[1]) > 20 for line in lines)  # a description each


def test_shipped_files_are_the_repository_folders() -> None:
    assert CAMPAIGNS.resolve() == (ROOT / "campaigns").resolve()  # one copy of each file


def test_a_shipped_campaign_by_name(capsys, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # no such file here: the name is looked up
    assert main(["validate", "case-study", "aero_recorded"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert re.search(r"case_study\.yaml: ok, 1 run\(s\), 10 s simulated; (about|under)", out[0])
    assert "aero_recorded.yaml: ok, 4 run(s), 48 s simulated" in out[1]  # rig, profiles, table
    assert main(["validate", "no-such-campaign"]) == 2
    assert "no-such-campaign: campaign file not found" in capsys.readouterr().err


def test_init_writes_a_starting_campaign_and_its_rig(capsys, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["init", "bracket-test"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bracket-test.yaml", "seed_rig.yaml"]
    text = (tmp_path / "bracket-test.yaml").read_text()
    assert "  name: bracket-test\n" in text and "  from: seed_rig.yaml" in text
    template = (ROOT / "campaigns/case_study.yaml").read_text().splitlines()[1:]
    comments = [line[line.index("#") :] for line in template if "#" in line]
    assert comments and all(comment in text for comment in comments)  # kept, every one
    assert (tmp_path / "seed_rig.yaml").read_text() == (ROOT / "rigs/seed_rig.yaml").read_text()
    capsys.readouterr()
    assert main(["validate", "bracket-test.yaml"]) == 0
    assert "bracket-test.yaml: ok, 1 run(s)" in capsys.readouterr().out
    assert main(["init", "second"]) == 0  # the same rig file beside it is shared
    (tmp_path / "seed_rig.yaml").write_text("# edited\n")
    before = (tmp_path / "bracket-test.yaml").read_text()
    assert main(["init", "bracket-test"]) == 2
    assert main(["init", "third"]) == 2  # its rig file would overwrite the edited one
    err = capsys.readouterr().err.splitlines()
    assert err[0].endswith("bracket-test.yaml: exists already; not overwriting it")
    assert "seed_rig.yaml: exists already and differs" in err[1]
    assert (tmp_path / "bracket-test.yaml").read_text() == before
    assert not (tmp_path / "third.yaml").exists()
    assert main(["init", "two words"]) == 2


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


MODULES = "import sys; from qualify.cli import main; main({argv}); print(sorted(sys.modules))"


def _imported(argv: list[str]) -> set[str]:
    code = MODULES.format(argv=argv)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    return set(eval(done.stdout.strip().splitlines()[-1]))


def test_quick_commands_import_nothing_compiled() -> None:
    heavy = {"numba", "numpy", "pandas", "pydantic", "scipy", "rerun", "qualify.sim"}
    assert _imported(["list"]) & heavy == set()
    for option in ("--help", "--version"):  # these exit inside argparse: ask -X importtime
        done = subprocess.run(
            [sys.executable, "-X", "importtime", QUALIFY, option], capture_output=True, text=True
        )
        assert done.returncode == 0 and done.stdout
        assert {line.split("|")[-1].strip() for line in done.stderr.splitlines()} & heavy == set()
    # validate needs the controllers' and loads' models (numba, pandas), never the kernel
    compiled = {"qualify.sim", "qualify.sim.kernel", "qualify.run", "rerun", "scipy.interpolate"}
    assert _imported(["validate", "campaigns/case_study.yaml"]) & compiled == set()


def _first_run_done(folder: Path) -> bool:
    return any(folder.glob("*/runs/*/result.json"))


@pytest.mark.parametrize("when", ["importing", "running"])
def test_ctrl_c_is_one_line_and_status_130(tmp_path: Path, when: str) -> None:
    """SIGINT to the whole process group, as a terminal sends it, with worker processes busy."""
    process = subprocess.Popen(
        [QUALIFY, "run", "monte-carlo-robustness", "--out", str(tmp_path), "--jobs", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + (0.3 if when == "importing" else 120)
    while time.monotonic() < deadline and not (when == "running" and _first_run_done(tmp_path)):
        time.sleep(0.05)
    assert process.poll() is None, process.communicate()
    os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert (process.returncode, err) == (
        130,
        "qualify: interrupted; finished runs are kept (use --resume)\n",
    )
