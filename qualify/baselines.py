"""Accepted baselines: a reviewed campaign folder copied aside, with a manifest of its hash.

``qualify baseline accept FOLDER [--as NAME | --to DIR]`` copies a finished
campaign output folder (``<out>/<campaign>``) to ``baselines/<NAME>`` (or DIR)
and writes ``baseline.json`` there: the SHA-256 of the copy's ``results.json``,
the campaign, its verdict and counts, where it came from and when. A copy, not
a reference: the next ``qualify run --out`` of the same campaign rewrites the
folder it was accepted from. ``results.json`` lists the size and SHA-256 of
every run's files, so the manifest's hash pins every signal in the baseline.

A baseline criterion names the baseline's folder. The campaign is refused
(exit 2) when that folder is missing, not a baseline, or its results.json no
longer has the accepted SHA-256; each run's criterion then carries what its
run needs from the baseline (the signals file's size and SHA-256), or the
reason it cannot be judged (no such run, a results format this qualify does not
read), which makes the criterion ``error`` on that run.
"""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qualify import __version__
from qualify.errors import OutputError
from qualify.evaluate.baseline import BaselineBand, band
from qualify.io.files import matches_entry, read_json, sha256_of, write_json
from qualify.sinks.results import RESULTS_FORMAT, now_utc, read_results
from qualify.validation import did_you_mean

MANIFEST_FILE = "baseline.json"
MANIFEST_FORMAT = 1
BASELINES_FOLDER = Path("baselines")  # where --as NAME puts a baseline (and no option)
RESULTS_FILE = "results.json"
SIGNALS_FILE = "signals.parquet"  # a run's signals (qualify.sinks.parquet.SIGNALS_FILE)
# not copied: a baseline's own manifest, a killed write's leftovers, and the mark of a
# campaign output (qualify run --out then refuses to replace the baseline's folder)
_COPIED_NOT = (MANIFEST_FILE, "*.tmp")


@dataclass(frozen=True)
class Baseline:
    """An accepted baseline, checked: its manifest and, where this qualify reads its results
    format, each run's signals file entry (``runs`` None with ``problem`` otherwise)."""

    folder: Path
    manifest: dict[str, Any]
    runs: dict[str, dict[str, Any]] | None
    problem: str = ""

    def provenance(self) -> dict[str, Any]:
        """What results.json's provenance records of the baseline."""
        keys = ("name", "campaign", "verdict", "accepted_utc", "source", "results_sha256")
        return {key: self.manifest.get(key) for key in keys}

    def for_run(self, run_id: str) -> dict[str, Any]:
        """What a run's baseline criterion needs: the run's signals file entry, or why it
        has none (``problem``)."""
        where = f"baseline {self.folder}"
        if self.runs is None:
            return {"problem": f"{where}: {self.problem}"}
        record = self.runs.get(run_id)
        if record is None:
            known = list(self.runs)
            shown = ", ".join(known[:5]) + (", ..." if len(known) > 5 else "")
            return {
                "problem": f"{where} has no run {run_id}{did_you_mean(run_id, known)} "
                f"(its runs: {shown or 'none'})"
            }
        if record.get("error"):
            return {"problem": f"{where}: its run {run_id} did not complete"}
        entry = record.get("files", {}).get(SIGNALS_FILE)
        if entry is None:
            return {"problem": f"{where}: its run {run_id} has no {SIGNALS_FILE}"}
        return {"signals": {"size": entry["size"], "sha256": entry["sha256"]}}


def open_baseline(folder: Path) -> Baseline:
    """The accepted baseline in ``folder``; raises :class:`OutputError` when there is none,
    or when its results.json is not the one accepted."""
    manifest_path = folder / MANIFEST_FILE
    if not folder.is_dir():
        raise OutputError(f"{folder}: no such baseline folder")
    try:
        manifest = read_json(manifest_path)
    except FileNotFoundError:
        raise OutputError(
            f"{folder}: not an accepted baseline (no {MANIFEST_FILE}); accept a reviewed "
            "campaign folder with qualify baseline accept FOLDER"
        ) from None
    except (OSError, ValueError) as exc:
        raise OutputError(f"{manifest_path}: not a readable baseline manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format_version") != MANIFEST_FORMAT:
        found = manifest.get("format_version") if isinstance(manifest, dict) else None
        raise OutputError(
            f"{manifest_path}: baseline manifest format {found}, this qualify {__version__} "
            f"reads format {MANIFEST_FORMAT}; accept the baseline again"
        )
    results = folder / RESULTS_FILE
    found = sha256_of(results) if results.is_file() else "none (the file is missing)"
    if found != manifest.get("results_sha256"):
        raise OutputError(
            f"{results}: SHA-256 {found}, but the baseline was accepted with "
            f"{manifest.get('results_sha256')} on {manifest.get('accepted_utc')}: the baseline "
            "changed after acceptance; accept a reviewed campaign folder again"
        )
    try:
        document = read_results(results)
    except OutputError as exc:  # a results format this qualify does not read
        return Baseline(folder, manifest, None, str(exc).removeprefix(f"{results}: "))
    return Baseline(folder, manifest, {r["id"]: r for r in document["runs"]})


def run_band(spec: dict[str, Any]) -> BaselineBand:
    """The band of a run's baseline criterion (its ``baseline`` entry, as
    :func:`criterion_baseline` made it), cut to the criterion's window; raises
    :class:`OutputError` with the reason the run cannot be judged against it."""
    import pyarrow.parquet as pq

    if spec.get("problem"):
        raise OutputError(spec["problem"])
    path = Path(spec["folder"]) / "runs" / spec["run"] / SIGNALS_FILE
    if not matches_entry(path, spec["signals"]):
        raise OutputError(
            f"{path}: missing, or its size or SHA-256 is not what the baseline's results.json "
            "recorded: the baseline changed after acceptance; accept it again"
        )
    signal = spec["signal"]
    columns = pq.read_schema(path).names
    if signal not in columns:
        raise OutputError(
            f"{path}: no signal {signal!r}{did_you_mean(signal, columns)} in the baseline's run"
        )
    table = pq.read_table(path, columns=["time_s", signal])
    time_s = table.column("time_s").to_numpy()
    values = np.asarray(table.column(signal).to_numpy(), dtype=float)
    whole = band(signal, time_s, values, spec["abs_tol"], spec["rel_tol"], spec["time_tol_s"])
    return whole.cut(*spec["window_s"])


def drawable_bands(criteria: list[dict[str, Any]]) -> dict[str, BaselineBand]:
    """The bands of a run's baseline criteria (results or specifications with a
    ``baseline`` entry) that can be drawn, by criterion id; one that cannot is left out
    (its criterion's result says why)."""
    bands = {}
    for criterion in criteria:
        if criterion.get("baseline"):
            try:
                bands[criterion["id"]] = run_band(criterion["baseline"])
            except (OutputError, OSError, ValueError):
                continue
    return bands


def criterion_baseline(
    baseline: Baseline, criterion: dict[str, Any], run_id: str
) -> dict[str, Any]:
    """A run's baseline criterion's ``baseline`` entry, all it needs to be judged: the
    criterion's signal and tolerances (``criterion["baseline"]``) and window, the
    baseline's folder and accepted hash, and what :meth:`Baseline.for_run` says."""
    return {
        **criterion["baseline"],
        "window_s": [criterion["start_s"], criterion["end_s"]],
        "folder": str(baseline.folder),
        "results_sha256": baseline.manifest["results_sha256"],
        "run": run_id,
        **baseline.for_run(run_id),
    }


# ----------------------------------------------------------------------------- accept


def _refusal(source: Path) -> str | None:
    """Why ``source`` cannot be accepted (None if it can): no campaign output, unfinished
    (a run's files not the ones its results.json lists), or errored."""
    results = source / RESULTS_FILE
    if not results.is_file():
        return (
            f"{source}: no {RESULTS_FILE}: not a finished campaign output folder "
            "(<out>/<campaign>); run the campaign to its end first"
        )
    document = read_results(results)
    if document["verdict"] == "error" or any(r.get("error") for r in document["runs"]):
        errored = [r["id"] for r in document["runs"] if r.get("error") or r["verdict"] == "error"]
        more = f" and {len(errored) - 5} more" if len(errored) > 5 else ""
        which = f" (runs in error: {', '.join(errored[:5])}{more})" if errored else ""
        return (
            f"{source}: campaign verdict {document['verdict']}{which}; a baseline holds "
            "every run's signals: fix the errors and run the campaign again"
        )
    for record in document["runs"]:
        run_dir = source / "runs" / record["id"]
        for name, entry in record.get("files", {}).items():
            if not matches_entry(run_dir / name, entry):
                return (
                    f"{run_dir / name}: missing, or not the file results.json lists: the "
                    "folder is unfinished or was changed after the campaign ran; run it again"
                )
    return None


def accept(
    source: Path, name: str | None = None, to: Path | None = None, replace: bool = False
) -> tuple[Path, dict[str, Any]]:
    """Copy the finished campaign folder ``source`` to ``to`` (default
    ``baselines/<name or the campaign's name>``) and write its manifest there; returns the
    baseline's folder and manifest. Raises :class:`OutputError` (exit 2) for a folder that
    is not a finished, error-free campaign output, or a target that exists (unless
    ``replace``: a baseline is replaced; anything else never)."""
    from qualify.run.executor import MARKER
    from qualify.run.lock import folder_lock

    source = Path(source)
    if name is not None and not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", name):
        raise OutputError(
            f"--as {name!r}: expected a folder name (letters, digits, '_', '.', '-'); "
            "--to DIR puts the baseline anywhere"
        )
    if not source.is_dir():
        raise OutputError(f"{source}: no such folder; expected a campaign output <out>/<campaign>")
    with folder_lock(source, "baseline accept"):  # no run, judge or report writing it
        refusal = _refusal(source)
        if refusal:
            raise OutputError(refusal)
        document = read_results(source / RESULTS_FILE)
        target = Path(to) if to is not None else BASELINES_FOLDER / (name or source.name)
        if target.resolve() == source.resolve() or target.resolve().is_relative_to(
            source.resolve()
        ):
            raise OutputError(f"{target}: inside the folder accepted; choose another --to")
        if target.exists():
            previous = (target / MANIFEST_FILE).is_file()
            if not (replace and previous):
                what = "a baseline" if previous else "not a baseline"
                hint = "; --replace replaces it" if previous else ": not touching it"
                raise OutputError(f"{target}: exists ({what}){hint}")
        results_sha256 = sha256_of(source / RESULTS_FILE)
        staging = target.with_name(f".{target.name}.accepting")
        shutil.rmtree(staging, ignore_errors=True)
        try:
            ignored = shutil.ignore_patterns(*_COPIED_NOT, MARKER)
            shutil.copytree(source, staging, ignore=ignored)
            if sha256_of(staging / RESULTS_FILE) != results_sha256:
                raise OutputError(f"{source}: changed while it was copied; accept it again")
            manifest = {
                "format_version": MANIFEST_FORMAT,
                "name": target.name,
                "campaign": document["campaign"]["name"],
                "verdict": document["verdict"],
                "counts": document["counts"],
                "runs": len(document["runs"]),
                "results_format": RESULTS_FORMAT,
                "results_sha256": results_sha256,
                "source": str(source.resolve()),
                "accepted_utc": now_utc(),
                "accepted_with": __version__,
                "campaign_sha256": document["provenance"]["campaign_sha256"],
            }
            write_json(staging / MANIFEST_FILE, manifest)
            if target.exists():
                shutil.rmtree(target)
            staging.rename(target)
        except OSError as exc:
            raise OutputError(f"{target}: cannot write the baseline ({exc.strerror})") from None
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return target, manifest
