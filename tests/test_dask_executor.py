"""The Dask executor: the same numbers as local processes, a killed worker costs only a retry."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

distributed = pytest.importorskip("distributed")

from qualify import plugins  # noqa: E402
from qualify.campaign.expand import expand  # noqa: E402
from qualify.campaign.loader import load_campaign  # noqa: E402
from qualify.cli import main  # noqa: E402
from qualify.evaluate.metrics import METRICS  # noqa: E402
from qualify.run.dask_executor import execute_run_on_worker  # noqa: E402
from qualify.run.executor import run_campaign  # noqa: E402
from qualify.sinks.recording import RecordingOptions  # noqa: E402
from qualify.sinks.results import code_sha256  # noqa: E402
from tests.campaign_files import write_small  # noqa: E402
from tests.test_extending import BIAS_CAMPAIGN, _recipe_code  # noqa: E402


def _runs(folder: Path) -> list[dict]:
    document = json.loads((folder / "results.json").read_text())
    return [
        {k: v for k, v in r.items() if k not in ("wall_s", "timing", "files")}
        for r in document["runs"]
    ]


@pytest.fixture(scope="module")
def cluster():
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as local,
        distributed.Client(local) as client,
    ):
        yield local, client


def test_dask_gives_the_same_numbers_as_local_processes(tmp_path: Path, cluster) -> None:
    _, client = cluster
    loaded = load_campaign(write_small(tmp_path, runs=3))
    run_campaign(loaded, expand(loaded), tmp_path / "local", jobs=1, progress=False)
    run_campaign(
        loaded, expand(loaded), tmp_path / "dask", executor="dask", client=client, progress=False
    )
    assert _runs(tmp_path / "local" / "small") == _runs(tmp_path / "dask" / "small")
    a = pd.read_parquet(tmp_path / "local" / "small" / "runs" / "pid-mc0002" / "signals.parquet")
    b = pd.read_parquet(tmp_path / "dask" / "small" / "runs" / "pid-mc0002" / "signals.parquet")
    assert a.equals(b)


def test_a_worker_killed_mid_run_costs_only_a_retry(tmp_path: Path, cluster) -> None:
    _, client = cluster
    loaded = load_campaign(write_small(tmp_path, runs=4, duration=20.0))
    specs = expand(loaded)
    out = tmp_path / "dask"
    thread = threading.Thread(
        target=run_campaign,
        args=(loaded, specs, out),
        kwargs={"executor": "dask", "client": client, "progress": False, "rerun": False},
    )
    thread.start()
    runs = out / "small" / "runs"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(runs.glob("*/result.json")):
        time.sleep(0.02)
    victim = next(iter(client.run(os.getpid).values()))  # a worker busy with its next run
    os.kill(victim, signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive()
    assert victim not in client.run(os.getpid).values()  # the nanny started a new worker
    local = tmp_path / "local"
    run_campaign(loaded, specs, local, jobs=2, progress=False, rerun=False)
    assert _runs(out / "small") == _runs(local / "small")  # every run present, same numbers


def test_a_worker_that_cannot_read_the_inputs_says_so(tmp_path: Path) -> None:
    profile = tmp_path / "p.csv"
    profile.write_text("time_s,theta_cmd_deg\n0,0\n0.1,1\n0.2,2\n0.3,1\n")
    spec = {
        "id": "r",
        "index": 0,
        "seed": 1,
        "parameters": {},
        "inputs_sha256": "x",
        "criteria_sha256": "y",
        "data": {"profile": {"type": "recorded", "file": str(profile)}},
    }
    record = execute_run_on_worker(
        spec,
        str(tmp_path / "run"),
        "app",
        RecordingOptions(enabled=False),
        {str(tmp_path / "elsewhere.csv"): "0" * 64},
        [],
        code_sha256(),
    )
    assert record["verdict"] == "error"
    assert "elsewhere.csv: cannot read it" in record["error"]
    assert "every Dask worker can read" in record["error"]
    assert json.loads((tmp_path / "run" / "result.json").read_text())["error"] == record["error"]


EMPTY_PLUGIN = '"""A plug-in that adds nothing."""\n'


@pytest.mark.parametrize(
    ("plugin", "code", "message"),
    [
        (None, "0" * 64, "runs other code than the client (code_sha256 "),
        (
            ("/nowhere/gone.py", "0" * 64),
            None,
            "--plugin /nowhere/gone.py: no such file; plug-ins must be on a path every Dask",
        ),
        (
            ("{tmp}/empty_plugin.py", "0" * 64),
            None,
            "is not the client's (000000000000); a worker loads a plug-in once: give every "
            "worker the same file and restart the workers",
        ),
    ],
    ids=["other-code", "plugin-not-found", "plugin-differs"],
)
def test_a_worker_of_other_code_or_without_the_plugins_says_so(
    tmp_path: Path, monkeypatch, plugin, code, message
) -> None:
    monkeypatch.setattr(plugins, "_LOADED", {})  # this test's plug-in only
    (tmp_path / "empty_plugin.py").write_text(EMPTY_PLUGIN)
    sources = [(plugin[0].format(tmp=tmp_path), plugin[1])] if plugin else []
    loaded = load_campaign(write_small(tmp_path, runs=1, duration=0.3))
    spec = vars(expand(loaded)[0])
    args = (RecordingOptions(enabled=False), {}, sources, code or code_sha256())
    record = execute_run_on_worker(spec, str(tmp_path / "run"), "small", *args)
    assert record["verdict"] == "error" and message in record["error"]
    assert record["error"].startswith("worker ")
    assert json.loads((tmp_path / "run" / "result.json").read_text())["error"] == record["error"]
    # an envelope-only task (a finished run's bins) leaves the run as it is
    (tmp_path / "run" / "result.json").write_text("{}")
    only = execute_run_on_worker(
        {**spec, "envelope_only": True}, str(tmp_path / "run"), "small", *args
    )
    assert only == {
        "index": spec["index"],
        "inputs_sha256": spec["inputs_sha256"],
        "envelope_only": True,
        "_envelope": None,
    }
    assert (tmp_path / "run" / "result.json").read_text() == "{}"


def test_dask_workers_load_the_clients_plugins(tmp_path: Path, capsys, monkeypatch) -> None:
    """``qualify --plugin ... run --executor dask``: a metric of the plug-in is judged on the
    workers as on local processes (the workers load it from its file)."""
    monkeypatch.setattr(plugins, "_LOADED", {})  # this test's plug-in only
    plugin = tmp_path / "bias_metric.py"
    plugin.write_text(_recipe_code("Recipe 3"))
    campaign = tmp_path / "bias.yaml"
    campaign.write_text(BIAS_CAMPAIGN)
    try:
        for executor in ("local", "dask"):
            argv = [
                "--plugin",
                str(plugin),
                "run",
                str(campaign),
                "--out",
                str(tmp_path / executor),
            ]
            assert main([*argv, "--executor", executor, "--jobs", "1", "--no-rerun"]) == 0
    finally:
        METRICS.pop("torque_bias_Nm", None)
    (run,) = _runs(tmp_path / "dask" / "bias")
    assert run["verdict"] == "pass" and run["code_sha256"] == code_sha256()
    assert [run] == _runs(tmp_path / "local" / "bias")


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path: Path, capsys) -> None:
    campaign = write_small(tmp_path, runs=1)
    status = main(
        [
            "run",
            str(campaign),
            "--out",
            str(tmp_path / "out"),
            "--executor",
            "dask",
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--no-rerun",
        ]
    )
    assert status == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
