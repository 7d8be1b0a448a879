"""The compiled kernel's disk cache is keyed by the sources compiled code can depend on:
an edit there gives a fresh cache, an edit elsewhere keeps the compiled kernel."""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import qualify
from qualify._compile_cache import compiled_sources, source_hash
from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop
from qualify.profiles import FunctionProfile
from qualify.rig import Rig
from qualify.sim import Scenario, simulate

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


def test_an_editors_lock_file_is_not_a_source(copy: Path) -> None:
    before = source_hash(copy)
    (copy / "sim" / ".#kernel.py").symlink_to("user@host.1234")  # emacs's, dangling
    (copy / "sim" / ".kernel.py").write_text("import numba  # a backup, never imported\n")
    assert source_hash(copy) == before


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


def test_runs_of_every_kind_reach_one_compiled_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """The loop is compiled (or read from the cache) once for all built-in runs: input
    tables that are read-only or strided (a constant speed broadcast over the run, a
    command that is a view) reach it as the same array type, not a new signature that
    numba compiles again for 20-40 s."""
    simulate_module = importlib.import_module("qualify.sim.simulate")  # not the function
    signatures = set()
    kernel_for = simulate_module.kernel_for

    def spied(controller, friction):
        kernel = kernel_for(controller, friction)

        def run(*arguments):
            signatures.add(tuple(numba.typeof(a) for a in arguments))
            return kernel(*arguments)

        return run

    monkeypatch.setattr(simulate_module, "kernel_for", spied)
    constant_speed = FunctionProfile(lambda t: (0.1 * t, 0.1, 0.0), 0.05)  # a scalar rate
    read_only = np.zeros(1000)
    read_only.flags.writeable = False
    held = FunctionProfile(lambda t: (read_only[: t.size], 0.0, 0.0), 0.05)
    simulate(Rig.ideal(), OpenLoop(), Scenario(actuator="prescribed", profile=constant_speed))
    simulate(Rig.ideal(), OpenLoop(amplitude_V=1.0), Scenario(actuator="coupled", profile=held))
    simulate(Rig(), AdaptiveFuzzySlidingMode(), Scenario(duration_s=0.05, actuator="locked"))
    assert len(signatures) == 1


def test_the_same_sources_elsewhere_read_the_compiled_code(tmp_path: Path) -> None:
    """Two copies of the package at different paths (a clone and an installed wheel) share
    the compiled code of the one that compiled first: numba's cache folders are named by
    the package's modules, under the folder keyed by the sources' hash."""
    call = (
        "from qualify.numerics import clamp; clamp(2.0, 1.0); "
        "print(sum(clamp.stats.cache_hits.values()), sum(clamp.stats.cache_misses.values()))"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    counts = []
    for copy_name in ("clone", "installed"):
        # new modification times, as a clone or an install has
        shutil.copytree(PACKAGE, tmp_path / copy_name / "qualify", copy_function=shutil.copy)
        env["PYTHONPATH"] = str(tmp_path / copy_name)
        done = subprocess.run(
            [sys.executable, "-c", call], env=env, cwd=tmp_path, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
        counts.append(done.stdout.split())
    assert counts == [["0", "1"], ["1", "0"]]  # compiled by the first, read by the second
    (folder,) = (tmp_path / "cache" / "qualify").iterdir()
    assert folder.name == f"numba-{source_hash(PACKAGE)}"
    assert {p.name for p in folder.iterdir()} == {"qualify"}  # numerics.py's package


def test_a_cache_folder_exported_by_qualify_is_rekeyed_one_set_by_the_user_is_kept(
    tmp_path: Path,
) -> None:
    """A qualify process exports its cache folder to what it starts; another copy of qualify
    started from it (other sources) must not read that folder's code, while a folder the
    user chose stays theirs."""
    show = "import qualify.jit, os; print(os.environ['NUMBA_CACHE_DIR'])"
    base = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "QUALIFY_"))}
    base["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    exported = {**base, "NUMBA_CACHE_DIR": str(tmp_path / "other"), "QUALIFY_NUMBA_CACHE_KEY": "0"}
    chosen = {**base, "NUMBA_CACHE_DIR": str(tmp_path / "mine")}
    seen = []
    for env in (exported, chosen):
        done = subprocess.run(
            [sys.executable, "-c", show], env=env, cwd=tmp_path, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
        seen.append(done.stdout.strip())
    own = tmp_path / "cache" / "qualify" / f"numba-{source_hash(PACKAGE)}"
    assert seen == [str(own), str(tmp_path / "mine")]
