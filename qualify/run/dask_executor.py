"""Run a campaign's runs as tasks on a Dask distributed cluster.

Each run is one task: ``execute_run(spec, run_dir, ...)`` with nothing but its
JSON run specification. Workers read the campaign's input files (recorded
profiles, hinge tables) and write their run's files under the output folder,
so both must be on paths every worker can read and write (a shared
filesystem; on one machine, any path). A worker checks its input files
against the hashes the client computed, loads the client's plug-ins from the
same paths and checks that it runs the same code as the client
(:func:`~qualify.sinks.results.code_sha256`); otherwise the run ends in error
saying why. Each run directory has one writer; the client writes the
campaign-level files. A worker that dies mid-run costs that run a retry
(the scheduler reschedules it); results are the same as with local processes.
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from qualify.campaign.expand import input_files
from qualify.errors import QualifyError
from qualify.io.files import sha256_of, write_json
from qualify.plugins import load_plugin_sources, plugin_sources
from qualify.run.worker import RESULT_FILE, error_record, execute_run
from qualify.sinks.recording import RecordingOptions
from qualify.sinks.results import code_sha256

SCHEDULER_ENV = "QUALIFY_DASK_SCHEDULER"


def execute_run_on_worker(
    spec: dict[str, Any],
    run_dir: str,
    campaign: str,
    recording: RecordingOptions,
    file_hashes: dict[str, str],
    plugins: list[tuple[str, str]],
    code: str,
) -> dict[str, Any]:
    """``execute_run`` after loading the client's ``plugins``
    (:func:`~qualify.plugins.plugin_sources`) and checking that this worker reads the same
    input files and runs the same ``code`` as the client
    (:func:`~qualify.sinks.results.code_sha256`); otherwise the run's error record (for
    an envelope-only task, no envelope bins and nothing written: the run stays as it is)."""
    problem = _worker_problem(file_hashes, plugins, code)
    if problem is None:
        return execute_run(spec, run_dir, campaign, recording)
    if spec.get("envelope_only"):
        return {
            "index": spec["index"],
            "inputs_sha256": spec["inputs_sha256"],
            "envelope_only": True,
            "_envelope": None,
        }
    record = error_record(spec, f"worker {socket.gethostname()}: {problem}")
    write_json(Path(run_dir) / RESULT_FILE, record)
    return record


def _worker_problem(
    file_hashes: dict[str, str], plugins: list[tuple[str, str]], code: str
) -> str | None:
    for path, expected in file_hashes.items():
        try:
            found = sha256_of(path)
        except OSError as exc:
            found, problem = None, f"cannot read it ({exc.strerror})"
        else:
            problem = "its content differs from the client's"
        if found != expected:
            return (
                f"input file {path}: {problem}; campaign files must be on a path every Dask "
                "worker can read"
            )
    problem = load_plugin_sources(plugins)
    if problem is None and code_sha256() != code:
        problem = (
            f"it runs other code than the client (code_sha256 {code_sha256()[:12]}, the "
            f"client's {code[:12]}): every worker needs the same qualify, Python and "
            "numerical libraries"
        )
    return problem


@contextmanager
def dask_client(scheduler: str | None, workers: int) -> Iterator[Any]:
    """A client of the given scheduler, or of a LocalCluster of ``workers`` processes."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise QualifyError(
            "--executor dask needs Dask distributed: pip install 'qualify[dask]'"
        ) from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="3s")
        except (OSError, TimeoutError) as exc:
            raise QualifyError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        except (ValueError, TypeError) as exc:  # not an address distributed can parse
            raise QualifyError(
                f"--scheduler {scheduler}: not a scheduler address ({exc}); expected "
                "tcp://host:port"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    with (
        LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def run_on_dask(
    client: Any,
    pending: list[tuple[dict[str, Any], str]],
    campaign: str,
    recording: RecordingOptions,
    collect: Callable[[dict[str, Any]], None],
) -> None:
    """Submit every (spec, run_dir) as a task and ``collect`` each record as it finishes."""
    from distributed import as_completed

    futures, plugins, code = [], plugin_sources(), code_sha256()
    for spec, run_dir in pending:
        hashes = {path: sha256_of(path) for path in input_files(spec["data"])}
        futures.append(
            client.submit(
                execute_run_on_worker,
                spec,
                run_dir,
                campaign,
                recording,
                hashes,
                plugins,
                code,
                key=f"qualify-{campaign}-{spec['id']}-{spec['inputs_sha256'][:12]}-{spec['criteria_sha256'][:8]}",
                pure=False,
                retries=2,
            )
        )
    for future in as_completed(futures):
        collect(future.result())
