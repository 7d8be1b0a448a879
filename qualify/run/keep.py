"""Which runs keep their per-run detail: a function of the campaign and the runs' results alone.

A run keeps its detail (signals.parquet at the storage rate, controller and
baseline files, its Rerun recording and its page) when the campaign is small
(``keep.all_up_to``), when it is judged on a rig log (measured), when it fails or
errors (``keep.failed``), when it is one
of the ``keep.worst`` runs of a criterion (smallest margin, ties to the lower
run index), or when it is in the deterministic sample (``keep.sample`` runs
chosen from the seed and the run indices). Every other run keeps its record
(metrics, criteria, verdict) and, with ``keep.others_rate_Hz``, its signals at
that rate. Nothing here depends on the order in which runs finished.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from typing import Any

from qualify.evaluate.criteria import PASS

FULL, SUMMARY = "full", "summary"  # a run record's ``detail``


def ranked_sample(seed: int, ids: Sequence[str], size: int, salt: str) -> list[int]:
    """The positions in ``ids`` of ``size`` runs: those with the smallest SHA-256 of (seed,
    salt, run id), in increasing order. The same runs for any order of ``ids``, and a run
    stays in the sample when runs are added beside it (an axis value, more draws) unless one
    of them ranks before it, as its seed stays its own (run ids, not indices)."""
    if size >= len(ids):
        return list(range(len(ids)))

    def priority(position: int) -> bytes:
        return hashlib.sha256(f"{seed}:{salt}:{ids[position]}".encode()).digest()

    return sorted(sorted(range(len(ids)), key=priority)[:size])


@dataclass(frozen=True)
class Detail:
    """What a worker stores for a run: ``full`` detail, or (False) full only when
    ``if_failed`` and the run does not pass; otherwise its signals every ``summary_every``-th
    sample (None: none)."""

    full: bool
    if_failed: bool = False
    summary_every: int | None = None

    def keeps(self, verdict: str) -> bool:
        """Whether a run with this verdict keeps its full detail."""
        return self.full or (self.if_failed and verdict != PASS)


def summary_every(keep: Any, control_rate_Hz: float) -> int | None:
    """Samples between two stored rows of a run that keeps no detail (None: no signals)."""
    if keep.others_rate_Hz is None:
        return None
    return max(1, round(control_rate_Hz / keep.others_rate_Hz))


def keeps_everything(keep: Any, runs: int) -> bool:
    """Whether a campaign of ``runs`` runs keeps every run's detail."""
    return runs <= keep.all_up_to


def planned_details(
    keep: Any,
    seed: int,
    ids: Sequence[str],
    control_rate_Hz: float,
    measured: Collection[int] = (),
) -> dict[int, Detail]:
    """Each run index's :class:`Detail` as known before any run (``ids``: the run ids in
    index order; ``measured``: the indices of runs judged on a rig log): every run full in a
    small campaign, a rig log's run and the sample full, the others full if they fail
    (``keep.failed``)."""
    runs = len(ids)
    if keeps_everything(keep, runs):
        return dict.fromkeys(range(runs), Detail(True))
    sampled = set(ranked_sample(seed, ids, keep.sample, "keep")) | set(measured)
    every = summary_every(keep, control_rate_Hz)
    return {
        i: Detail(True) if i in sampled else Detail(False, keep.failed, every) for i in range(runs)
    }


def worst_runs(records: list[dict[str, Any]], criterion: str, count: int) -> list[int]:
    """The indices of the ``count`` runs with the smallest margin on ``criterion`` (a value
    beyond any limit, stored as null with verdict fail, first; errored runs and runs the
    criterion does not apply to are not ranked); ties go to the lower run index."""
    ranked = []
    for record in records:
        result = next((c for c in record.get("criteria", []) if c["id"] == criterion), None)
        if result is None or record.get("error") or result["verdict"] not in (PASS, "fail"):
            continue
        margin = result["margin"]
        if margin is None:
            if result["verdict"] != "fail":
                continue
            margin = -math.inf
        ranked.append((margin, record["index"]))
    return [index for _, index in sorted(ranked)[:count]]


def kept_runs(
    keep: Any, seed: int, records: list[dict[str, Any]], criteria: list[str]
) -> dict[int, list[str]]:
    """Run index -> why it keeps its detail (``all``, ``measured``, ``failed``,
    ``worst:<criterion>``, ``sample``), for the runs that keep it; from the records alone."""
    if keeps_everything(keep, len(records)):
        return {r["index"]: ["all"] for r in records}
    reasons: dict[int, list[str]] = {}
    for r in records:  # a rig log's run is the evidence, never summarised
        if r.get("measured"):
            reasons.setdefault(r["index"], []).append("measured")
    if keep.failed:
        for r in records:
            if r["verdict"] != PASS:
                reasons.setdefault(r["index"], []).append("failed")
    for criterion in criteria:
        for index in worst_runs(records, criterion, keep.worst):
            reasons.setdefault(index, []).append(f"worst:{criterion}")
    for position in ranked_sample(seed, [r["id"] for r in records], keep.sample, "keep"):
        reasons.setdefault(records[position]["index"], []).append("sample")
    return dict(sorted(reasons.items()))
