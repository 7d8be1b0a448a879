"""What a campaign will cost, known before any run is expanded or simulated.

Counted in closed form from the campaign (runs = the matrix's axis lengths
times the Monte Carlo draws), so a 10^8-run matrix is refused in
microseconds rather than expanded. The per-step and per-run figures are
measured on this project's runs (docs/campaigns.md, "What a campaign
costs") and are estimates: good to a factor of about two, which is what a
refusal needs.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path

from qualify.campaign.loader import CampaignError, LoadedCampaign
from qualify.campaign.matrix import count_runs
from qualify.measured.files import log_files

WORKER_BASE_BYTES = 350e6  # a worker process with the compiled kernel loaded
BYTES_PER_STEP = 320.0  # peak memory per control period of one run (signals and copies)
SECONDS_PER_STEP = 4.0e-7  # wall time per control period and RK4 substep (single core)
SECONDS_PER_RUN = 0.03  # storing, judging and rendering a run, beyond its simulation
STORED_BYTES_PER_VALUE = 5.0  # a float in signals.parquet after byte-stream split and LZ4
RECORDED_BYTES_PER_VALUE = 27.5  # a logged row x column in the run's .rrd (its only copy)
PAGE_BYTES = 150e3  # a run's report page and its JSON files
SUMMARY_BYTES = 6e3  # spec.json and result.json of a run that keeps no detail
MAX_STEPS = 1e15  # control periods of one run (a day at 10 kHz is 8.6e8): beyond, no estimate
COLUMNS = 42  # signals.parquet's 36 (rig and flight) and the controller's diagnostics


@dataclass(frozen=True)
class Cost:
    """A campaign's size and its estimated needs."""

    runs: int
    simulated_s: float  # over all runs (twice for runs with an uncompensated baseline)
    steps_per_run: int  # control periods of the longest run
    worker_bytes: float  # peak memory of one worker process
    disk_bytes: float  # every output file (the failing runs beyond the keep policy's count aside)
    cpu_s: float  # summed over the workers
    measured: int = 0  # of the runs, those judged on rig logs (counted without their length)

    def summary(self, jobs: int) -> str:
        """One line for ``validate`` and ``run``."""
        logs = (
            f" ({self.measured} judged on rig logs, counted without their length: the time "
            "and disk below leave out their signals and model checks)"
            if self.measured
            else ""
        )
        return (
            f"{self.runs} run(s){logs}, {quantity(self.simulated_s, 's')} simulated; "
            f"{_duration(self.cpu_s / max(1, min(jobs, self.runs)))} on {jobs} worker(s) "
            "(with the kernel compiled), "
            f"{quantity(self.worker_bytes, 'B')} a worker, {quantity(self.disk_bytes, 'B')} "
            "on disk"
        )


def quantity(value: float, unit: str) -> str:
    """``value`` with an SI prefix, three significant digits (``13.9 MB``)."""
    for factor, prefix in ((1e15, "P"), (1e12, "T"), (1e9, "G"), (1e6, "M"), (1e3, "k")):
        if value >= factor:
            return f"{value / factor:.3g} {prefix}{unit}"
    return f"{value:.3g} {unit}"


def _duration(seconds: float) -> str:
    if seconds < 1:
        return "under a second"
    if seconds < 120:
        return f"about {seconds:.0f} s"
    if seconds < 7200:
        return f"about {seconds / 60:.0f} min"
    return f"about {seconds / 3600:.3g} h"


def _longest_duration(loaded: LoadedCampaign) -> float:
    c = loaded.campaign
    if c.simulation.duration_s is not None:
        return c.simulation.duration_s
    names = c.matrix.get("profile", list(c.profiles))
    durations = [c.profiles[name].duration_s for name in names]
    if not durations:  # the schema requires a duration or a profile; say so if not
        raise CampaignError(
            f"{loaded.locate('simulation')}: simulation.duration_s: required key missing "
            "(no profile gives the runs a length)"
        )
    return max(durations)


def estimate(loaded: LoadedCampaign) -> Cost:
    """The campaign's runs counted without expanding them, and what they will need."""
    c = loaded.campaign
    runs = count_runs(c)
    logs = sum(len(log_files(loaded, name, spec)) for name, spec in c.measured.items())
    duration = _longest_duration(loaded) if runs else 0.0
    rate = c.simulation.control_rate_Hz
    if not duration * rate <= MAX_STEPS:  # also inf and nan
        field = "simulation.duration_s" if c.simulation.duration_s is not None else "profiles"
        raise CampaignError(
            f"{loaded.locate(field)}: {field}: a run of {duration:.6g} s at {rate:g} Hz is "
            f"{duration * rate:.3g} control periods; expected at most {MAX_STEPS:.0e} "
            f"({MAX_STEPS / rate:.3g} s at that rate)"
        )
    steps = math.ceil(duration * rate)
    baseline = 2 if any(k.metric == "surplus_suppression_pct" for k in c.criteria) else 1
    substeps = c.simulation.substeps or 4  # automatic: a few substeps a period
    stored_rows = duration * (c.simulation.storage_rate_Hz or rate)
    logged_rows = duration * c.logging.rate_Hz if c.logging.rerun else 0.0
    per_run_disk = (
        stored_rows * COLUMNS * STORED_BYTES_PER_VALUE * baseline
        + logged_rows * COLUMNS * RECORDED_BYTES_PER_VALUE
        + PAGE_BYTES
    )
    keep = c.keep  # the failing runs keep their detail too: not known before they run
    detailed = (
        runs if runs <= keep.all_up_to else min(runs, keep.worst * len(c.criteria) + keep.sample)
    )
    summary_rows = duration * keep.others_rate_Hz if keep.others_rate_Hz else 0.0
    per_summary_disk = SUMMARY_BYTES + summary_rows * COLUMNS * STORED_BYTES_PER_VALUE
    return Cost(  # a measured run counts as storing and rendering (its log's length unread)
        runs=runs + logs,
        simulated_s=runs * duration * baseline,
        steps_per_run=steps,
        worker_bytes=WORKER_BASE_BYTES + steps * BYTES_PER_STEP,
        disk_bytes=detailed * per_run_disk
        + (runs - detailed) * per_summary_disk
        + logs * PAGE_BYTES,
        cpu_s=runs * (steps * substeps * SECONDS_PER_STEP * baseline + SECONDS_PER_RUN)
        + logs * SECONDS_PER_RUN,
        measured=logs,
    )


def available_memory_bytes() -> float:
    """Memory the system can give without swapping (MemAvailable), or +inf if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return math.inf


def free_disk_bytes(folder: Path) -> float:
    """Free space on the file system that holds ``folder`` (or its nearest existing parent)."""
    folder = folder.resolve()
    while not folder.exists():
        folder = folder.parent
    return float(shutil.disk_usage(folder).free)


def check_fits(
    loaded: LoadedCampaign,
    cost: Cost,
    jobs: int,
    max_runs: int,
    out: Path | None = None,
) -> None:
    """Refuse (exit 2) a campaign beyond the run cap, the free memory or (with ``out``) the
    free disk; the message names what binds and how to go on anyway (``--force``)."""
    where = f"{loaded.path}"
    problems = []
    if cost.runs > max_runs:
        problems.append(f"{cost.runs} runs, more than the cap of {max_runs} (--max-runs)")
    workers = max(1, min(jobs, cost.runs))
    memory = cost.worker_bytes * workers
    available = available_memory_bytes()
    if memory > available:
        problems.append(
            f"{quantity(memory, 'B')} of memory ({workers} worker(s) of "
            f"{quantity(cost.worker_bytes, 'B')}: {cost.steps_per_run} control periods a run), "
            f"{quantity(available, 'B')} available"
        )
    if out is not None:
        free = free_disk_bytes(out)
        if cost.disk_bytes > free:
            problems.append(
                f"{quantity(cost.disk_bytes, 'B')} of output, {quantity(free, 'B')} free "
                f"under {out}"
            )
    if problems:
        raise CampaignError(
            f"{where}: too large for this machine: {'; '.join(problems)}; shorten the runs, "
            "lower the rates or the matrix, or give --force to run it anyway"
        )
