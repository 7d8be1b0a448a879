"""The shipped Monte Carlo campaign grown to N runs, end to end, for `make bench`.

``campaigns/monte_carlo.yaml`` as shipped (10 s manoeuvre, 10 kHz control, signals
stored at 200 Hz, Rerun at 100 Hz, the default keep policy and envelopes) with
``monte_carlo.runs`` set to N, run on 2 workers as ``qualify run`` runs it (results,
junit.xml, recordings, envelopes, run pages, campaign page). Each N runs in a fresh
process, so that its peak memory is its own. Measured:

- ``wall_s``: from the first run to the campaign page written;
- ``disk_bytes``: the campaign folder, allocated blocks (``du``), and ``apparent_bytes``;
- ``worker_peak_rss_MB``: the largest peak resident set of the forked worker processes
  (``RUSAGE_CHILDREN``; it counts the pages a worker shares with the campaign process it
  was forked from, so it follows that process's size); ``worker_peak_private_MB``: the
  largest memory of a worker's own (private pages, ``/proc/<pid>/smaps_rollup``, sampled
  every second; the workers live for the whole campaign, so it grows if a worker's memory
  grows with the runs); ``campaign_peak_rss_MB``: the campaign process's;
- ``campaign_cpu_s`` and ``workers_cpu_s``: CPU time (user + system) of the campaign process
  (collecting records, envelopes, results, pages) and of the workers, over the campaign;
- ``worker_page_faults_per_run``: the workers' minor page faults over the campaign, per run
  (memory given back to the kernel and faulted in again,
  :func:`qualify.processes.hold_freed_memory`);
- ``stolen_cpu_pct``: the cores' time the hypervisor gave to other guests meanwhile
  (:mod:`benchmarks.machine`; a slow figure with much stolen is the machine's);
  ``paired_slowdown``: before and after the campaign, how much slower a compute-bound loop
  ran on both CPUs at once than alone (1.0: two cores; 2.0: two hardware threads of one
  core, :func:`benchmarks.machine.paired_slowdown`);
- ``per_run_ms``: each part's time summed over the runs' records and divided by N
  (simulate, judge, store, log, report: the run page); ``campaign_page_s``: rendering the
  campaign page once more from results.json; ``kept``: runs that kept their detail;
- ``run_alone_ms``: before and after the campaign, the median of 7 simulations of its first
  run in this process, recording what an unkept run records (the machine's speed of the
  hour); ``wall_over_run_alone``: the campaign's wall time in those (their mean): a figure
  of the code that the hour changes less (10,000 runs on 2 workers cannot take under 5000).

    python -m benchmarks.monte_carlo_scale 100 1000 [10000]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from benchmarks.machine import StolenCPU, paired_slowdown

ROOT = Path(__file__).resolve().parent.parent
PARTS = ("simulate_s", "judge_s", "store_s", "log_s", "report_s")
JOBS = 2
LARGE_RUNS = 10_000
LARGE_ENV = "QUALIFY_BENCH_10000"  # set to 1: `make bench` also runs 10,000 runs


def campaign_text(runs: int) -> str:
    """The shipped Monte Carlo campaign with ``runs`` runs (its rig file found from here)."""
    text = (ROOT / "campaigns" / "monte_carlo.yaml").read_text()
    text = text.replace("from: ../rigs/", f"from: {ROOT / 'rigs'}/")
    assert "runs: 120\n" in text, "campaigns/monte_carlo.yaml no longer has runs: 120"
    return text.replace("runs: 120\n", f"runs: {runs}\n")


def _disk(folder: Path) -> tuple[int, int]:
    """(allocated, apparent) bytes of the files under ``folder``."""
    allocated = apparent = 0
    for path in folder.rglob("*"):
        if path.is_file():
            stat = path.stat()
            allocated += stat.st_blocks * 512
            apparent += stat.st_size
    return allocated, apparent


def _private_MB(pid: str) -> float:
    """A process's private resident memory [MB] (0 if it has gone)."""
    try:
        lines = Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()
    except OSError:
        return 0.0
    fields = dict(line.split(":", 1) for line in lines[1:])
    return sum(int(fields[k].split()[0]) for k in ("Private_Clean", "Private_Dirty")) / 1024


class PrivateMemory(threading.Thread):
    """The largest private memory of any child process of this one, sampled every second."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.peak_MB = 0.0
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.wait(1.0):
            for task in Path("/proc/self/task").iterdir():
                for pid in (task / "children").read_text().split():
                    self.peak_MB = max(self.peak_MB, _private_MB(pid))


def _cpu_s(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def measure_here(runs: int, out: Path) -> dict[str, Any]:
    """Run the campaign of ``runs`` runs into ``out`` in this process; the figures."""
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign
    from qualify.run.executor import run_campaign
    from qualify.sinks.report import render_campaign_page

    path = out / "monte_carlo.yaml"
    path.write_text(campaign_text(runs))
    loaded = load_campaign(path)
    specs = expand(loaded)
    alone_before = run_alone_s(specs[0])
    paired_before = paired_slowdown()
    private = PrivateMemory()
    private.start()
    cpu_before = _cpu_s(resource.RUSAGE_SELF), _cpu_s(resource.RUSAGE_CHILDREN)
    faults_before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_minflt
    start = time.perf_counter()
    with StolenCPU() as stolen:
        outcome = run_campaign(loaded, specs, out / "out", jobs=JOBS, progress=False)
    wall = time.perf_counter() - start
    campaign_cpu = _cpu_s(resource.RUSAGE_SELF) - cpu_before[0]
    workers_cpu = _cpu_s(resource.RUSAGE_CHILDREN) - cpu_before[1]
    faults = resource.getrusage(resource.RUSAGE_CHILDREN).ru_minflt - faults_before
    private.stop.set()
    private.join()
    campaign_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    worker_rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    paired = [paired_before, paired_slowdown()]  # after: its child has this process's size
    alone = [alone_before, run_alone_s(specs[0])]
    os.sync()  # the bytes counted are on the disk
    allocated, apparent = _disk(outcome.folder)
    document = json.loads((outcome.folder / "results.json").read_text())
    records = document["runs"]
    started = time.perf_counter()
    page = render_campaign_page(outcome.folder)
    page_s = time.perf_counter() - started
    return {
        "runs": runs,
        "jobs": JOBS,
        "wall_s": wall,
        "wall_per_run_ms": 1000 * wall / runs,
        "counts": document["counts"],
        "kept": len(document["kept"]["runs"]),
        "disk_bytes": allocated,
        "apparent_bytes": apparent,
        "disk_bytes_per_run": allocated / runs,
        "worker_peak_rss_MB": worker_rss,
        "worker_peak_private_MB": private.peak_MB,
        "campaign_peak_rss_MB": campaign_rss,
        "campaign_cpu_s": campaign_cpu,
        "workers_cpu_s": workers_cpu,
        "worker_page_faults_per_run": faults / runs,
        "stolen_cpu_pct": stolen.pct,
        "paired_slowdown": paired,
        "run_alone_ms": [1000 * a for a in alone],
        "wall_over_run_alone": wall / (sum(alone) / 2),
        "per_run_ms": {
            p: 1000 * sum(r["timing"].get(p, 0.0) for r in records) / runs for p in PARTS
        },
        "campaign_page_s": page_s,
        "campaign_page_bytes": page.stat().st_size,
    }


def run_alone_s(spec: Any) -> float:
    """The median wall time of 7 simulations of ``spec`` in this process, recording the
    tracking signals alone (as a run that keeps no detail does), after one not counted."""
    from qualify.run.worker import build, tracking
    from qualify.sim import simulate

    rig, controller, scenario, options, _ = build(spec.data)
    simulate(rig, controller, scenario, tracking(options))
    times = []
    for _ in range(7):
        start = time.perf_counter()
        simulate(rig, controller, scenario, tracking(options))
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(runs: int) -> dict[str, Any]:
    """:func:`measure_here` in a fresh process, in a temporary folder removed after."""
    with tempfile.TemporaryDirectory() as tmp:
        done = subprocess.run(
            [sys.executable, "-m", "benchmarks.monte_carlo_scale", "--one", str(runs), tmp],
            check=True,
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
    return json.loads(done.stdout.strip().splitlines()[-1])


def default_counts() -> list[int]:
    """100 and 1000 runs; also 10,000 when QUALIFY_BENCH_10000=1 (minutes)."""
    return [100, 1000] + ([LARGE_RUNS] if os.environ.get(LARGE_ENV) == "1" else [])


def print_table(results: list[dict[str, Any]]) -> None:
    """The figures of each N side by side."""
    print(
        f"{'monte_carlo.yaml grown to N runs':<34}" + "".join(f"{r['runs']:>12}" for r in results)
    )

    def row(label: str, values: list[float], form: str) -> None:
        print(f"{label:<34}" + "".join(f"{v:>12{form}}" for v in values))

    row("  wall [s]", [r["wall_s"] for r in results], ".1f")
    row("  wall per run [ms]", [r["wall_per_run_ms"] for r in results], ".1f")
    for p in PARTS:
        row(f"  {p.removesuffix('_s')} per run [ms]", [r["per_run_ms"][p] for r in results], ".1f")
    row("  runs keeping detail", [r["kept"] for r in results], "d")
    row("  on disk [MB]", [r["disk_bytes"] / 1e6 for r in results], ".1f")
    row("  on disk per run [kB]", [r["disk_bytes_per_run"] / 1e3 for r in results], ".1f")
    row("  worker peak RSS [MB]", [r["worker_peak_rss_MB"] for r in results], ".0f")
    row("  worker peak private [MB]", [r["worker_peak_private_MB"] for r in results], ".0f")
    row("  campaign process peak RSS [MB]", [r["campaign_peak_rss_MB"] for r in results], ".0f")
    row("  campaign process CPU [s]", [r["campaign_cpu_s"] for r in results], ".1f")
    row("  workers CPU [s]", [r["workers_cpu_s"] for r in results], ".1f")
    faults = [r.get("worker_page_faults_per_run", 0.0) for r in results]
    row("  worker page faults per run", faults, ".0f")
    row("  CPU stolen by the host [%]", [r["stolen_cpu_pct"] or 0.0 for r in results], ".1f")
    for when, i in (("before", 0), ("after", 1)):
        values = [(r.get("paired_slowdown") or [None, None])[i] or 0.0 for r in results]
        row(f"  both CPUs: slowdown {when}", values, ".2f")
    for when, i in (("before", 0), ("after", 1)):
        values = [(r.get("run_alone_ms") or [0.0, 0.0])[i] for r in results]
        row(f"  one run alone, {when} [ms]", values, ".1f")
    row("  wall / one run alone", [r.get("wall_over_run_alone") or 0.0 for r in results], ".0f")
    row("  campaign page render [s]", [r["campaign_page_s"] for r in results], ".2f")
    row("  campaign page [kB]", [r["campaign_page_bytes"] / 1e3 for r in results], ".0f")


def main() -> None:
    """Measure the N given (or :func:`default_counts`), print them, write bench/scale.json."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="*", type=int, help="N (default: 100 1000)")
    parser.add_argument("--one", nargs=2, metavar=("N", "FOLDER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(measure_here(int(args.one[0]), Path(args.one[1]))))
        return
    results = [measure(n) for n in args.runs or default_counts()]
    out = ROOT / "bench" / "scale.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print_table(results)
    print(f"written to {out}")


if __name__ == "__main__":
    main()
