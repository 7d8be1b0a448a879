"""`make bench`: speed of the simulation, as ratios measured in this one process.

Writes ``bench/results.json`` and prints a table. Measured now:

- ``cli_start_s``: the command line's start-up, a fresh process each time (best
  of 5): ``qualify --help``, ``--version``, ``list`` and ``validate`` of the
  case study (targets: 0.3 s for help, 1 s for validate);
- ``cold_start_s``: a fresh interpreter importing qualify and running a short
  simulation, with the compiled kernel loaded from numba's on-disk cache;
- ``single_run_rtf``: simulated seconds per wall second of one 10 s run of the
  full coupled rig: the seed's case study (actuator under test with its servo,
  LuGre friction on, the AFSMC at 10 kHz, 10 Nm/deg load) on the realistic rig
  with its measurement chain, median of the runs timed over a few seconds;
  ``measurement_chain_cost_ratio``: its wall time over the same run with ideal
  sensing (``Rig.ideal()``), timed in the same process; ``tracking_signals_cost_ratio``:
  the same run recording the tracking signals alone (what a run that keeps no detail
  records, ``SimOptions.signals``) over it recording every signal.
- ``report_1000``: the HTML report of a 1000-run campaign (1 s runs, no
  logging): render time per run on 2 workers, size of the campaign's
  index.html, and its load time in headless Chromium when available.
- ``dask_overhead_per_run_s``: a 100-run campaign of 1 s runs (no logging) on
  a 2-worker Dask LocalCluster against the local 2-process pool, wall time
  difference per run (cluster start-up excluded).
- ``peers``: the reference loop of issue 7 (seed rig with ideal sensing, prescribed actuator,
  AFSMC, 10 kHz, 10 s manoeuvre) in qualify and in plain peers (pure Python
  RK4, scipy solve_ivp RK45 and LSODA between control samples, python-control
  over 1 s extrapolated to 10 s); ``speedup_vs_solve_ivp_rk45``. The peers
  must agree with qualify within 1 % on torque tracking or the bench fails.
- ``batch_rtf_per_core``: 100 Monte Carlo runs of the case study, simulation
  only, on 1 and on 2 worker processes; real-time factor per core;
  ``worker_memory``: peak memory of a fresh worker after 5 and 50 logged runs;
  ``length_scaling``: one run of 1, 10 and 100 s (best of three; ``*_first``: the first).
- ``campaign_1000_runs_wall_s``: a 1000-run Monte Carlo of the 10 s case study on
  2 workers, Rerun at 1 kHz, signals stored at 1 kHz, results, JUnit and the
  full HTML report, end to end, with the time split; the default keep policy keeps
  the detail (signals at 1 kHz, recording, page) of the failing, worst and sampled runs.
  Each campaign's ``stolen_cpu_pct`` is the cores' time the hypervisor gave to other
  guests meanwhile, and ``paired_slowdown_before`` how much slower a compute-bound loop
  ran on both CPUs at once than alone just before it (1.0: two cores; 2.0: two hardware
  threads of one core; :mod:`benchmarks.machine`).
- ``campaign_wall_s_by_runs``: the same campaign with 10, 100 and 1000 runs
  (wall time should grow linearly);
- ``campaign_100``: a 100-run Monte Carlo of that case study on 2 workers,
  Rerun logging at 1 kHz and signals stored at 1 kHz: wall time, the time
  split into simulate / store / log (summed over runs), the recording's size
  per simulated second (of the runs that kept their detail: above 200 runs the
  default keep policy keeps it for the failing, worst and sampled runs only).
- ``monte_carlo_scale``: the shipped ``campaigns/monte_carlo.yaml`` grown to 100 and
  1000 runs (and 10,000 with ``QUALIFY_BENCH_10000=1``), each in a fresh process: wall
  time, bytes on disk, peak memory of the workers, cost per run by part
  (``benchmarks/monte_carlo_scale.py``; ``make bench-scale`` runs it alone).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from benchmarks.machine import StolenCPU, paired_slowdown
from qualify.control import AdaptiveFuzzySlidingMode
from qualify.rig import Rig
from qualify.sim import SimOptions, simulate
from qualify.studies.case_study import case_study_scenario

OUT = Path("bench/results.json")
DURATION_S = 10.0
SINGLE_RUN_WINDOW_S = 3.0  # single runs timed for at least this long (about 90 runs)

COLD_START = """
import time; t = time.perf_counter()
from qualify.control import AdaptiveFuzzySlidingMode
from qualify.rig import Rig
from qualify.sim import simulate
from qualify.studies.case_study import case_study_scenario
simulate(Rig(), AdaptiveFuzzySlidingMode(), case_study_scenario())
print(time.perf_counter() - t)
"""


def cold_start_s() -> float:
    """Seconds for a fresh process to import and run one 10 s case-study run (cache warm)."""
    subprocess.run([sys.executable, "-c", COLD_START], check=True, capture_output=True)
    out = subprocess.run([sys.executable, "-c", COLD_START], check=True, capture_output=True)
    return float(out.stdout.decode().strip().splitlines()[-1])


CLI_COMMANDS = {
    "help": ["--help"],
    "version": ["--version"],
    "list": ["list"],
    "validate": ["validate", "campaigns/case_study.yaml"],
}


def cli_start_s(repeats: int = 5) -> dict[str, float]:
    """Best wall time of each quick command of ``qualify``, each in a fresh process."""
    command = str(Path(sys.executable).with_name("qualify"))
    best = {}
    for name, args in CLI_COMMANDS.items():
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            subprocess.run([command, *args], check=True, capture_output=True)
            times.append(time.perf_counter() - start)
        best[name] = min(times)
    return best


def single_run_wall_s(rig: Rig | None = None, options: SimOptions | None = None) -> list[float]:
    """Wall times of full coupled 10 s runs for SINGLE_RUN_WINDOW_S, after one not counted
    (the first 10 s run in a process takes 50-60 ms instead of 31-35: its 18 MB signal
    table's first touch and huge pages; ``cold_start_s`` measures a first run).

    A window of seconds rather than a few runs: this virtual machine has spells of
    seconds in which the same run takes 45-50 ms instead of 32-35 (user time, no page
    faults: the host), and seven runs could fall entirely into one.
    """
    scenario = case_study_scenario()
    controller = AdaptiveFuzzySlidingMode()
    rig = rig or Rig()
    simulate(rig, controller, scenario, options)
    times: list[float] = []
    window_start = time.perf_counter()
    while time.perf_counter() - window_start < SINGLE_RUN_WINDOW_S:
        start = time.perf_counter()
        simulate(rig, controller, scenario, options)
        times.append(time.perf_counter() - start)
    return times


CAMPAIGN_100 = """
campaign: {name: bench-100}
seed: 1
simulation: {storage_rate_Hz: 1000}
logging: {rate_Hz: 1000}
actuator: coupled
profiles: {manoeuvre: {type: manoeuvre}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 10}}
controllers: {afsmc: {type: afsmc}}
criteria: [{id: TT-1, metric: torque_rms_pct, limit: 1.0, window: {start_s: 0.5}}]
monte_carlo:
  runs: 100
  dispersions: {rig.shaft.stiffness_Nm_per_rad: {distribution: normal, sigma_pct: 7}}
"""


def logged_campaign(count: int = 100) -> dict[str, float]:
    """Wall time and time split of a Monte Carlo campaign with logging, on 2 workers."""
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign
    from qualify.run.executor import run_campaign
    from qualify.sinks.report import render_campaign_page, render_run_pages

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(CAMPAIGN_100.replace("runs: 100", f"runs: {count}"))
        loaded = load_campaign(path)
        paired = paired_slowdown()
        start = time.perf_counter()
        with StolenCPU() as stolen:
            run_campaign(loaded, expand(loaded), Path(tmp) / "out", jobs=2, progress=False)
        wall = time.perf_counter() - start
        folder = Path(tmp) / "out" / "bench-100"
        start_report = time.perf_counter()
        render_run_pages(folder, jobs=2)
        render_campaign_page(folder)
        report_s = time.perf_counter() - start_report
        runs = json.loads((folder / "results.json").read_text())["runs"]
        split = {
            k: sum(r["timing"].get(k, 0.0) for r in runs)
            for k in ("simulate_s", "store_s", "log_s")
        }
        sizes = [  # the runs that kept their detail (the keep policy, above 200 runs)
            (folder / "runs" / r["id"] / "recording.rrd").stat().st_size
            for r in runs
            if r["detail"] == "full"
        ]
        measured = {
            "wall_s": wall,
            "stolen_cpu_pct": stolen.pct,
            "paired_slowdown_before": paired,
            **split,
            "log_over_simulate": split["log_s"] / split["simulate_s"],
            "recording_bytes_per_simulated_s": statistics.mean(sizes) / DURATION_S,
            "runs_keeping_detail": len(sizes),
            "campaign_recording_bytes": (folder / "bench-100.rrd").stat().st_size,
            "report_rerender_s": report_s,
        }
    # the campaign's files still being written to the disk would slow what is measured next
    os.sync()
    return measured


CAMPAIGN_1000 = """
campaign: {name: bench-1000}
seed: 3
simulation: {duration_s: 1.0, storage_rate_Hz: 1000}
logging: {rerun: false}
actuator: coupled
profiles: {sine: {type: sine, amplitude_deg: 4, frequency_Hz: 2}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 10}}
controllers: {afsmc: {type: afsmc}}
criteria:
  - {id: TT-1, metric: torque_rms_pct, limit: 1.0, window: {start_s: 0.2}}
  - {id: TT-2, metric: torque_max_Nm, limit: 0.05 Nm, window: {start_s: 0.2}}
  - {id: PT-2, metric: position_max_deg, limit: 0.5 deg, window: {start_s: 0.2}}
monte_carlo:
  runs: 1000
  dispersions: {rig.shaft.stiffness_Nm_per_rad: {distribution: normal, sigma_pct: 7}}
"""


def _browser_load_s(page: Path) -> float | None:
    """Seconds until the load event of a page in headless Chromium (None without a browser)."""
    from scripts.find_browser import find_browser

    found = find_browser()
    if found is None:
        return None
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=found[0], args=["--no-sandbox", "--disable-gpu"]
        )
        tab = browser.new_page()
        start = time.perf_counter()
        tab.goto(page.resolve().as_uri())
        tab.wait_for_load_state("load")
        elapsed = time.perf_counter() - start
        browser.close()
    return elapsed


def report_1000() -> dict[str, float | None]:
    """Render time and size of the report of a 1000-run campaign."""
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign
    from qualify.run.executor import run_campaign
    from qualify.sinks.report import render_campaign_report

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.yaml"
        path.write_text(CAMPAIGN_1000)
        loaded = load_campaign(path)
        run_campaign(loaded, expand(loaded), Path(tmp) / "out", jobs=2, progress=False)
        folder = Path(tmp) / "out" / "bench-1000"
        start = time.perf_counter()
        page = render_campaign_report(folder, jobs=2)
        wall = time.perf_counter() - start
        runs = json.loads((folder / "results.json").read_text())["runs"]
        kept = next(r["id"] for r in runs if r["detail"] == "full")
        return {
            "render_wall_s": wall,
            "render_per_run_ms": 1000 * wall / 1000,
            "index_html_bytes": page.stat().st_size,
            "run_page_bytes": (folder / "runs" / kept / "index.html").stat().st_size,
            "index_load_in_chromium_s": _browser_load_s(page),
        }


@contextmanager
def _environment_restored() -> Iterator[None]:
    """This process's environment as it was on entry, afterwards: a Dask LocalCluster leaves
    ``MALLOC_TRIM_THRESHOLD_`` (and ``PYTHONHASHSEED``) in it, which the processes the next
    benchmarks start would inherit (their runs' judging took 5.5 ms instead of 2.3)."""
    environment = dict(os.environ)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(environment)


def dask_overhead() -> dict[str, float] | None:
    """Per-run overhead of the Dask executor against the local pool (None without Dask)."""
    try:
        import distributed
    except ImportError:
        return None
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign
    from qualify.run.executor import run_campaign

    text = CAMPAIGN_1000.replace("runs: 1000", "runs: 100").replace("bench-1000", "bench-dask")
    with tempfile.TemporaryDirectory() as tmp, _environment_restored():
        path = Path(tmp) / "bench.yaml"
        path.write_text(text)
        loaded = load_campaign(path)
        specs = expand(loaded)
        start = time.perf_counter()
        run_campaign(loaded, specs, Path(tmp) / "local", jobs=2, progress=False)
        local = time.perf_counter() - start
        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            client.run(
                lambda: __import__("qualify.run.executor")
            )  # workers import and load the kernel
            start = time.perf_counter()
            run_campaign(
                loaded, specs, Path(tmp) / "dask", executor="dask", client=client, progress=False
            )
            dask = time.perf_counter() - start
    return {
        "local_wall_s": local,
        "dask_wall_s": dask,
        "dask_overhead_per_run_s": (dask - local) / len(specs),
    }


def main() -> None:
    """Run the benchmarks, print a table, write bench/results.json."""
    cli = cli_start_s()
    cold = cold_start_s()
    walls = single_run_wall_s()
    median = statistics.median(walls)
    ideal_median = statistics.median(single_run_wall_s(Rig.ideal()))
    tracking_median = statistics.median(single_run_wall_s(options=SimOptions(signals="tracking")))
    campaign_10 = logged_campaign(10)
    campaign = logged_campaign()
    campaign_1000 = logged_campaign(1000)
    by_runs = {10: campaign_10, 100: campaign, 1000: campaign_1000}
    report = report_1000()
    dask = dask_overhead()
    from benchmarks.monte_carlo_scale import default_counts, measure, print_table

    scale = [measure(n) for n in default_counts()]
    from benchmarks.peers.compare import compare
    from benchmarks.scaling import MEMORY_RUNS, batch, length_scaling, worker_memory

    batches = [batch(1), batch(2)]
    memory = worker_memory()
    lengths = length_scaling()
    peers = compare()
    results = {
        "single_run_rtf": DURATION_S / median,
        "single_run_wall_s": median,
        "single_run_wall_s_all": walls,
        "single_run_ideal_sensing_wall_s": ideal_median,
        "measurement_chain_cost_ratio": median / ideal_median,
        "single_run_tracking_signals_wall_s": tracking_median,
        "tracking_signals_cost_ratio": tracking_median / median,
        "cli_start_s": cli,
        "cold_start_s": cold,
        "campaign_100": campaign,
        "campaign_1000": campaign_1000,
        "campaign_1000_runs_wall_s": campaign_1000["wall_s"],
        "campaign_wall_s_by_runs": {str(n): c["wall_s"] for n, c in by_runs.items()},
        "report_1000": report,
        "monte_carlo_scale": scale,
        "dask": dask,
        "peers": peers,
        "batch": batches,
        "batch_rtf_per_core": batches[1]["rtf_per_core"],
        "length_scaling_wall_s": lengths,
        "worker_memory": memory,
        "speedup_vs_solve_ivp_rk45": peers["scipy solve_ivp RK45"]["speedup"],
        "numpy": np.__version__,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=2) + "\n")
    print(f"{'benchmark':<34} {'value':>12}")
    print(f"{'one 10 s coupled run, wall [s]':<34} {median:>12.4f}")
    print(f"{'real-time factor [sim s / wall s]':<34} {results['single_run_rtf']:>12.1f}")
    spread = f"{min(walls):.4f} {max(walls):.4f}"
    print(f"{'  runs timed; fastest, slowest [s]':<34} {len(walls):>5} {spread}")
    chain = results["measurement_chain_cost_ratio"]
    print(f"{'  against ideal sensing (x time)':<34} {chain:>12.3f}")
    tracked = results["tracking_signals_cost_ratio"]
    print(f"{'  tracking signals alone (x time)':<34} {tracked:>12.3f}")
    print(f"{'cold start + one run, cached [s]':<34} {cold:>12.3f}")
    for name, args in CLI_COMMANDS.items():
        print(f"{'qualify ' + ' '.join(args[:1]) + ' [s]':<34} {cli[name]:>12.3f}")
    print(f"{'100-run campaign, 2 workers [s]':<34} {campaign['wall_s']:>12.2f}")
    for key in ("simulate_s", "store_s", "log_s"):
        print(f"{'  summed over runs: ' + key:<34} {campaign[key]:>12.2f}")
    print(f"{'  logging / simulation time':<34} {campaign['log_over_simulate']:>12.2f}")
    kb = campaign["recording_bytes_per_simulated_s"] / 1e3
    print(f"{'  recording [kB / simulated s]':<34} {kb:>12.1f}")
    print(f"{'1000-run campaign end to end [s]':<34} {campaign_1000['wall_s']:>12.1f}")
    if campaign_1000["stolen_cpu_pct"] is not None:
        print(f"{'  CPU stolen by the host [%]':<34} {campaign_1000['stolen_cpu_pct']:>12.1f}")
    if campaign_1000["paired_slowdown_before"] is not None:
        paired = campaign_1000["paired_slowdown_before"]
        print(f"{'  both CPUs: slowdown before':<34} {paired:>12.2f}")
    for key in ("simulate_s", "store_s", "log_s"):
        print(f"{'  summed over runs: ' + key:<34} {campaign_1000[key]:>12.1f}")
    print(f"{'  report re-render [s]':<34} {campaign_1000['report_rerender_s']:>12.1f}")
    for n, c in by_runs.items():
        label = f"{n} runs: wall [s], per run [ms]"
        print(f"{label:<34} {c['wall_s']:>12.2f} {1000 * c['wall_s'] / n:>8.1f}")
    print(f"{'1000-run report, render [s]':<34} {report['render_wall_s']:>12.2f}")
    print(f"{'  per run [ms]':<34} {report['render_per_run_ms']:>12.2f}")
    print(f"{'  index.html [kB]':<34} {report['index_html_bytes'] / 1e3:>12.0f}")
    load = report["index_load_in_chromium_s"]
    print(
        f"{'  index.html load in Chromium [s]':<34} {load if load is None else f'{load:.2f}':>12}"
    )
    if dask:
        local, remote = dask["local_wall_s"], dask["dask_wall_s"]
        print(f"{'100 x 1 s runs: local pool [s]':<34} {local:>12.2f}")
        print(f"{'  on a Dask LocalCluster [s]':<34} {remote:>12.2f}")
        print(
            f"{'  Dask overhead per run [ms]':<34} {1000 * dask['dask_overhead_per_run_s']:>12.1f}"
        )
    for b in batches:
        label = f"100 runs on {b['workers']} core(s), sim only [s]"
        print(f"{label:<34} {b['wall_s']:>12.2f}")
        print(f"{'  real-time factor per core':<34} {b['rtf_per_core']:>12.1f}")
    for runs in MEMORY_RUNS:
        value = memory[f"peak_rss_after_{runs}_runs_MB"]
        print(f"{f'worker peak memory, {runs} runs [MB]':<34} {value:>12.0f}")
    for length, wall in lengths.items():
        label = "one run of " + length.removesuffix("_first").replace("_", " ")
        label += ", first [s]" if length.endswith("_first") else " [s]"
        print(f"{label:<34} {wall:>12.3f}")
    print()
    print_table(scale)
    print()
    print(f"{'reference loop (10 s)':<38} {'wall [s]':>9} {'x slower':>9} {'agreement':>10}")
    for name, row in peers.items():
        note = "" if row["horizon_s"] == 10.0 else f"  (from {row['horizon_s']:g} s, extrapolated)"
        agree = f"{100 * row['agreement']:.3f} %" if "agreement" in row else "-"
        print(f"{name:<38} {row['wall_s_per_run']:>9.2f} {row['speedup']:>9.0f} {agree:>10}{note}")
    print(f"written to {OUT}")


if __name__ == "__main__":
    main()
