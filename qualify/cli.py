"""The ``qualify`` command line.

    qualify run CAMPAIGN... [--out DIR] [--jobs N] [--resume] [--executor dask]
    qualify validate CAMPAIGN...
    qualify judge DIR [--campaign FILE] [--jobs N]
    qualify view DIR [--run ID]
    qualify report DIR
    qualify compare A B [--out DIR] [--margin-tolerance PCT] [--run-pages N]
    qualify init NAME
    qualify schema
    qualify list
    qualify demo | case-study

A CAMPAIGN is a file, or the name of a shipped campaign (``qualify list``).
Exit status: 0 all pass, 1 a criterion failed or a run errored, 2 invalid
input or usage, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM). User
mistakes are one clear message on stderr, never a traceback. Each command
imports what it needs when it runs, so ``--help``, ``--version``, ``list``
and ``validate`` load no compiled code.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path

from qualify import __version__
from qualify.errors import QualifyError

EXIT_PASS, EXIT_FAIL, EXIT_INVALID, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


def _demo(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from qualify.control import OpenLoop
    from qualify.profiles import MultiSineProfile, SineComponent
    from qualify.rig import Rig
    from qualify.sim import Scenario, simulate
    from qualify.units import DEG_PER_RAD

    # A smooth deflection history with reversals: 6 deg at 0.7 Hz plus 2 deg at 3.1 Hz.
    profile = MultiSineProfile(
        components=[
            SineComponent(amplitude_deg=6.0, frequency_Hz=0.7),
            SineComponent(amplitude_deg=2.0, frequency_Hz=3.1),
        ]
    )
    scenario = Scenario(duration_s=args.duration_s, actuator="coupled", profile=profile)
    simulate(Rig(), OpenLoop(), Scenario(duration_s=0.01, profile=profile))  # warm-up
    start = time.perf_counter()
    result = simulate(Rig(), OpenLoop(), scenario)
    wall = time.perf_counter() - start
    sig, energy = result.signals, result.energy
    error_deg = (sig.theta_a_rad - sig.theta_cmd_rad) * DEG_PER_RAD
    rows = [
        ("simulated time", f"{args.duration_s:g} s at {1 / result.control_period_s:g} Hz control"),
        ("integration", f"RK4, {result.substeps} substep(s), h = {result.step_s * 1e6:g} us"),
        ("wall time", f"{wall:.3f} s ({args.duration_s / wall:.0f}x real time)"),
        ("surplus torque, peak", f"{sig.torque_load_Nm.abs().max():.2f} Nm (controller output 0)"),
        ("friction, peak", f"{sig.friction_Nm.abs().max():.2f} Nm"),
        ("position error, RMS", f"{math.sqrt(np.mean(error_deg**2)):.3f} deg"),
        ("position error, max", f"{error_deg.abs().max():.3f} deg"),
        ("energy balance residual", f"{energy.residual_J / energy.electrical_in_J:.1e} of input"),
    ]
    print("qualify demo: uncompensated loading motor on the coupled rig (seed parameters)")
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    return EXIT_PASS


def _case_study(args: argparse.Namespace) -> int:
    from qualify.studies.case_study import case_study_report

    print(case_study_report())
    return EXIT_PASS


def _campaign_file(path: Path) -> Path:
    """``path``, or the shipped campaign it names when no such file exists."""
    if path.is_file():
        return path
    from qualify.shipped import find_shipped

    return find_shipped(str(path)) or path  # a missing file is reported by the loader


def _load_all(args: argparse.Namespace, out: Path | None = None):
    """Every campaign loaded, its cost checked against the machine (unless ``--force``),
    then expanded; with ``out`` the free disk there is checked too."""
    from qualify.campaign.cost import check_fits, estimate
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign

    loaded = []
    jobs = _jobs(args)
    for path in args.campaigns:
        campaign = load_campaign(_campaign_file(path), confine=args.confine)
        cost = estimate(campaign)
        if not args.force:
            check_fits(campaign, cost, jobs, args.max_runs, out)
        loaded.append((campaign, expand(campaign), cost))
    names = [c.campaign.campaign.name for c, _, _ in loaded]
    for name in names:
        if names.count(name) > 1:
            raise QualifyError(f"two campaigns are named {name!r}: their outputs would collide")
    return loaded


def _jobs(args: argparse.Namespace) -> int:
    return getattr(args, "jobs", None) or os.cpu_count() or 1


def _validate(args: argparse.Namespace) -> int:
    for campaign, _, cost in _load_all(args):
        print(f"{campaign.path}: ok, {cost.summary(_jobs(args))}")
    return EXIT_PASS


def _run(args: argparse.Namespace) -> int:
    from qualify.evaluate.criteria import ERROR, FAIL, PASS
    from qualify.run.executor import run_campaign

    campaigns = _load_all(args, args.out)  # everything is validated before anything runs
    jobs = _jobs(args)
    from qualify.run.dask_executor import SCHEDULER_ENV

    scheduler = args.scheduler or os.environ.get(SCHEDULER_ENV)
    status = EXIT_PASS
    summary: list[tuple[str, str, str, str, str]] = []
    for loaded, specs, _ in campaigns:
        executor = args.executor or loaded.campaign.execution.executor
        address = scheduler or loaded.campaign.execution.scheduler
        start = time.perf_counter()
        outcome = run_campaign(
            loaded,
            specs,
            args.out,
            jobs=jobs,
            resume=args.resume,
            progress=not args.no_progress and sys.stderr.isatty(),
            rerun=not args.no_rerun,
            executor=executor,
            scheduler=address,
        )
        counts = outcome.counts
        resumed = f", {outcome.skipped} resumed" if outcome.skipped else ""
        tally = f"{counts[PASS]} pass, {counts[FAIL]} fail, {counts[ERROR]} error{resumed}"
        elapsed = time.perf_counter() - start
        verdict = outcome.verdict.upper()
        print(f"{outcome.name}: {verdict} ({tally}; {elapsed:.1f} s) -> {outcome.folder}")
        for reason in outcome.reasons:
            print(f"  {reason}")
        if outcome.recording_error:
            print(
                f"qualify: warning: {outcome.name}: no campaign recording: "
                f"{outcome.recording_error}",
                file=sys.stderr,
            )
        if outcome.envelopes_missing:
            print(
                f"qualify: warning: {outcome.name}: the envelopes miss "
                f"{outcome.envelopes_missing} runs that could not be simulated again for them "
                "(results.json: envelopes_missing); --resume tries again",
                file=sys.stderr,
            )
        if outcome.verdict != PASS:
            status = EXIT_FAIL
        runs = str(sum(counts.values()))
        report = str(outcome.folder / "index.html")
        summary.append((outcome.name, runs, verdict, f"{elapsed:.1f}", report))
    from qualify.sinks.report import render_index

    if len(summary) > 1:
        _print_table(("campaign", "runs", "verdict", "time [s]", "report"), summary)
    print(f"reports: {render_index(args.out)}")
    return EXIT_PASS if args.exit_zero else status


def _print_table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> None:
    """Columns aligned to their widest cell; numbers right-aligned."""
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    numeric = [all(row[i].replace(".", "").isdigit() for row in rows) for i in range(len(header))]
    for row in (header, *rows):
        cells = [
            cell.rjust(width) if right else cell.ljust(width)
            for cell, width, right in zip(row, widths, numeric, strict=True)
        ]
        print("  ".join(cells).rstrip())


def _judge(args: argparse.Namespace) -> int:
    from qualify.evaluate.criteria import PASS
    from qualify.run.judge import judge_folder

    judgement = judge_folder(args.folder, args.campaign, jobs=args.jobs or os.cpu_count() or 1)
    for line in judgement.changed:
        print(line)
    again = f"; {judgement.resimulated} run(s) simulated again" if judgement.resimulated else ""
    if judgement.unkept:
        print(
            f"{args.folder}: {judgement.unkept} run(s) kept no full-rate signals (keep policy): "
            "they were simulated again to be judged"
        )
    if judgement.detail_missing:
        print(
            f"{args.folder}: {len(judgement.detail_missing)} run(s) the keep policy now keeps "
            f"have no stored detail ({', '.join(judgement.detail_missing[:5])}"
            f"{', ...' if len(judgement.detail_missing) > 5 else ''}): "
            "qualify run --resume stores it"
        )
    print(
        f"{args.folder}: {judgement.verdict.upper()} (was {judgement.verdict_before.upper()}; "
        f"{len(judgement.changed)} verdict(s) changed{again})"
    )
    for reason in judgement.reasons:
        print(f"  {reason}")
    return EXIT_PASS if judgement.verdict == PASS else EXIT_FAIL


def _view(args: argparse.Namespace) -> int:
    from qualify.sinks.layout import RECORDING_FILE, layout_file

    folder = args.folder
    if args.run:
        target = folder / "runs" / args.run / RECORDING_FILE
    else:
        target = folder / f"{folder.resolve().name}.rrd"
    if not target.is_file():
        what = f"run {args.run!r}" if args.run else "this campaign"
        raise QualifyError(f"{target}: no Rerun recording of {what} (was it run with --no-rerun?)")
    viewer = [sys.executable, "-m", "rerun_cli", str(target)]
    layout = layout_file(folder, folder.resolve().name)  # the campaign's file holds it already
    if args.run and layout.is_file():
        viewer.append(str(layout))
    if not args.run:  # the campaign's file holds its layout and envelopes; the kept runs theirs
        viewer += sorted(str(p) for p in (folder / "runs").glob(f"*/{RECORDING_FILE}"))
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        os.execv(sys.executable, viewer)
    port = str(args.port)
    data = "rerun%2Bhttp%3A%2F%2Flocalhost%3A9876%2Fproxy"  # the viewer's own gRPC server
    print(f"no display: open http://127.0.0.1:{port}?url={data} in a browser (Ctrl-C stops it)")
    sys.stdout.flush()
    serve = [*viewer, "--web-viewer", "--web-viewer-port", port, "--bind", "127.0.0.1"]
    os.execv(sys.executable, serve)
    return EXIT_PASS  # not reached


def _report(args: argparse.Namespace) -> int:
    from qualify.run.lock import folder_lock
    from qualify.sinks.report import render_campaign_report, render_index

    with folder_lock(args.folder, "report"):
        page = render_campaign_report(args.folder, jobs=args.jobs or os.cpu_count() or 1)
    render_index(args.folder.resolve().parent)
    print(f"{args.folder}: report written to {page}")
    return EXIT_PASS


MAX_PRINTED_REGRESSIONS = 30  # the rest are in comparison.json and on its page


def _compare(args: argparse.Namespace) -> int:
    from qualify.run.compare import compare_folders

    comparison, out = compare_folders(
        args.a, args.b, args.out, args.margin_tolerance, args.run_pages
    )
    regressions = comparison["regressions"]
    for regression in regressions[:MAX_PRINTED_REGRESSIONS]:
        print(f"regression: {regression['message']}")
    if len(regressions) > MAX_PRINTED_REGRESSIONS:
        more = len(regressions) - MAX_PRINTED_REGRESSIONS
        print(f"regression: ... and {more} more (all in {out / 'comparison.json'})")
    for note in comparison["notes"]:
        print(f"qualify: warning: {note}", file=sys.stderr)
    runs = comparison["runs"]
    unmatched = (
        f"; unmatched: {len(runs['only_a'])} only in A, {len(runs['only_b'])} only in B"
        if runs["only_a"] or runs["only_b"]
        else ""
    )
    outcome = "B REGRESSES" if comparison["regressed"] else "no regression"
    verdict = comparison["verdict"]
    print(
        f"{args.a} -> {args.b}: {verdict['a'].upper()} -> {verdict['b'].upper()}, {outcome} "
        f"({len(regressions)} regression(s); {runs['matched']} run(s) matched, "
        f"{runs['changed']} changed{unmatched}) -> {out / 'index.html'}"
    )
    return EXIT_FAIL if comparison["regressed"] else EXIT_PASS


def _baseline_accept(args: argparse.Namespace) -> int:
    from qualify.baselines import accept

    target, manifest = accept(args.folder, args.name, args.to, args.replace)
    print(
        f"{args.folder} -> {target}: baseline {manifest['name']!r} of campaign "
        f"{manifest['campaign']} ({manifest['verdict'].upper()}, {manifest['runs']} run(s)), "
        f"results.json SHA-256 {manifest['results_sha256']}"
    )
    return EXIT_PASS


def _schema(args: argparse.Namespace) -> int:
    import json

    if args.markdown:
        from qualify.campaign.reference import render_reference

        print(render_reference(), end="")
        return EXIT_PASS
    from qualify.campaign.json_schema import campaign_json_schema

    print(json.dumps(campaign_json_schema(), indent=2))
    return EXIT_PASS


def _list(args: argparse.Namespace) -> int:
    from qualify.shipped import shipped_campaigns

    for campaign in shipped_campaigns():
        print(f"{campaign.name} ({campaign.path.name}): {campaign.description}")
    return EXIT_PASS


def _init(args: argparse.Namespace) -> int:
    from qualify.campaign.starter import write_starter

    for path in write_starter(args.name, Path.cwd()):
        print(f"wrote {path.name}")
    print(f"next: qualify validate {args.name.removesuffix('.yaml')}.yaml")
    return EXIT_PASS


CAMPAIGN_HELP = "a campaign file, or a shipped campaign's name (qualify list)"


MAX_RUNS = 100_000  # a campaign beyond this needs --max-runs or --force


def _cost_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--max-runs", type=int, default=MAX_RUNS, help=f"refuse more runs ({MAX_RUNS})"
    )
    parser.add_argument(
        "--force", action="store_true", help="run even what exceeds the run cap, memory or disk"
    )
    parser.add_argument(
        "--confine", action="store_true", help="read no file outside each campaign's folder"
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qualify", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"qualify {__version__}")
    parser.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="MODULE",
        help="import a plug-in first (a .py file or a module name; repeatable): "
        "see docs/extending.md",
    )
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run campaigns and write their results")
    run.add_argument("campaigns", nargs="+", type=Path, metavar="CAMPAIGN", help=CAMPAIGN_HELP)
    run.add_argument("--out", type=Path, default=Path("reports"), help="output folder (reports/)")
    run.add_argument("--jobs", type=int, default=None, help="worker processes (all cores)")
    run.add_argument("--resume", action="store_true", help="keep finished runs, do the rest")
    _cost_arguments(run)
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-rerun", action="store_true", help="write no Rerun recordings")
    run.add_argument(
        "--executor",
        choices=["local", "dask"],
        default=None,
        help="local processes (default) or a Dask cluster",
    )
    run.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        default=None,
        help="Dask scheduler (also QUALIFY_DASK_SCHEDULER); none: a LocalCluster",
    )
    run.add_argument(
        "--exit-zero",
        action="store_true",
        help="exit 0 when every campaign ran, whatever the verdicts",
    )
    run.set_defaults(handler=_run)

    validate = commands.add_parser("validate", help="check campaign files without running")
    validate.add_argument("campaigns", nargs="+", type=Path, metavar="CAMPAIGN", help=CAMPAIGN_HELP)
    validate.add_argument("--jobs", type=int, default=None, help="workers to estimate for")
    _cost_arguments(validate)
    validate.set_defaults(handler=_validate)

    judge = commands.add_parser("judge", help="re-evaluate stored runs against the criteria")
    judge.add_argument("folder", type=Path, metavar="DIR", help="<out>/<campaign>")
    judge.add_argument("--campaign", type=Path, help="campaign file (default: the one recorded)")
    judge.add_argument("--jobs", type=int, default=None, help="worker processes (all cores)")
    judge.set_defaults(handler=_judge)

    report = commands.add_parser(
        "report", help="re-render a campaign's HTML report from its results"
    )
    report.add_argument("folder", type=Path, metavar="DIR", help="<out>/<campaign>")
    report.add_argument("--jobs", type=int, default=None, help="worker processes (all cores)")
    report.set_defaults(handler=_report)

    compare = commands.add_parser(
        "compare", help="compare two campaign folders (A before, B after); exit 1 if B regresses"
    )
    compare.add_argument("a", type=Path, metavar="A", help="<out>/<campaign> before")
    compare.add_argument("b", type=Path, metavar="B", help="<out>/<campaign> after")
    compare.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output folder (./compare-<A's campaign>[-vs-<B's campaign>])",
    )
    compare.add_argument(
        "--margin-tolerance",
        type=float,
        default=1.0,
        metavar="PCT",
        help="a margin may shrink by this %% of its limit before B regresses (1)",
    )
    compare.add_argument(
        "--run-pages",
        type=int,
        default=50,
        metavar="N",
        help="changed runs given a page with their signals overlaid (50)",
    )
    compare.set_defaults(handler=_compare)

    baseline = commands.add_parser("baseline", help="accepted baselines of baseline criteria")
    baseline_commands = baseline.add_subparsers(dest="baseline_command", required=True)
    accept = baseline_commands.add_parser(
        "accept",
        help="copy a reviewed campaign folder to a baseline, its results.json hash recorded",
    )
    accept.add_argument("folder", type=Path, metavar="FOLDER", help="<out>/<campaign>, finished")
    where = accept.add_mutually_exclusive_group()
    where.add_argument(
        "--as", dest="name", metavar="NAME", help="to ./baselines/NAME (default: the folder's name)"
    )
    where.add_argument("--to", type=Path, metavar="DIR", help="to DIR")
    accept.add_argument("--replace", action="store_true", help="replace a baseline already there")
    accept.set_defaults(handler=_baseline_accept)

    view = commands.add_parser("view", help="open a campaign's Rerun recording in the viewer")
    view.add_argument("folder", type=Path, metavar="DIR", help="<out>/<campaign>")
    view.add_argument("--run", help="open this run's own recording")
    view.add_argument("--port", type=int, default=9090, help="web viewer port without a display")
    view.set_defaults(handler=_view)

    schema = commands.add_parser("schema", help="print the campaign JSON Schema")
    schema.add_argument("--markdown", action="store_true", help="the authoring reference instead")
    schema.set_defaults(handler=_schema)
    commands.add_parser("list", help="list the shipped campaigns").set_defaults(handler=_list)
    init = commands.add_parser(
        "init", help="write a commented starting campaign and its rig file here"
    )
    init.add_argument("name", metavar="NAME", help="the campaign's name; writes NAME.yaml")
    init.set_defaults(handler=_init)

    demo = commands.add_parser("demo", help="one demonstration simulation of the rig")
    demo.add_argument("--duration-s", type=float, default=10.0, help="simulated time [s]")
    demo.set_defaults(handler=_demo)
    commands.add_parser("case-study", help="the seed's case study in numbers").set_defaults(
        handler=_case_study
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qualify`` command; Ctrl-C (SIGTERM) at any point is one line and
    status 130 (143)."""
    interrupted: list[int] = []

    def on_interrupt(signum: int, frame: object) -> None:
        interrupted.append(signum)
        raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, on_interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    command = None
    try:
        args = _parser().parse_args(argv)
        command = args.command
        if getattr(args, "jobs", None) is not None and args.jobs < 1:
            print("qualify: error: --jobs: expected a whole number >= 1", file=sys.stderr)
            return EXIT_INVALID
        if args.plugin:
            from qualify.plugins import load_plugin

            for plugin in args.plugin:
                load_plugin(plugin)
        status = args.handler(args)
        # an interrupt swallowed inside a library (while numba loads its cache, say) still
        # must not end as a pass
        return _interrupted(command, interrupted) if interrupted else status
    except KeyboardInterrupt:
        return _interrupted(command, interrupted)
    except QualifyError as exc:
        print(f"qualify: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except BrokenPipeError:  # the reader went away (qualify ... | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_PASS
    except Exception:
        if interrupted:  # compiled extensions may wrap the interrupt (pydantic-core: SchemaError)
            return _interrupted(command, interrupted)
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _interrupted(command: str | None, signals: list[int]) -> int:
    """One line, and 130 for Ctrl-C (SIGINT) or 143 for SIGTERM (128 + the signal)."""
    kept = "; finished runs are kept (use --resume)" if command == "run" else ""
    terminated = signals[:1] == [signal.SIGTERM]
    print(f"qualify: {'terminated' if terminated else 'interrupted'}{kept}", file=sys.stderr)
    return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED


def entry() -> None:
    """The console script: :func:`main`, then exit. After an interrupt the interpreter's
    own teardown (about a second of freeing modules and caches) is skipped, so that the
    command ends within a second of Ctrl-C or SIGTERM; every file is closed by then."""
    status = main()
    if status in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":
    entry()
