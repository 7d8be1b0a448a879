"""The ``qualify`` command line.

    qualify run CAMPAIGN.yaml... [--out DIR] [--jobs N] [--resume] [--executor dask]
    qualify validate CAMPAIGN.yaml...
    qualify judge DIR [--campaign FILE]
    qualify view DIR [--run ID]
    qualify report DIR
    qualify schema
    qualify list
    qualify demo | case-study

Exit status: 0 all pass, 1 a criterion failed or a run errored, 2 invalid
input or usage. User mistakes are one clear message on stderr, never a
traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from qualify import __version__
from qualify.errors import QualifyError
from qualify.profiles import MultiSineProfile, SineComponent

EXIT_PASS, EXIT_FAIL, EXIT_INVALID = 0, 1, 2
SHIPPED = Path(__file__).resolve().parent.parent / "campaigns"

# A smooth deflection history with reversals: 6 deg at 0.7 Hz plus 2 deg at 3.1 Hz.
DEMO_PROFILE = MultiSineProfile(
    components=[
        SineComponent(amplitude_deg=6.0, frequency_Hz=0.7),
        SineComponent(amplitude_deg=2.0, frequency_Hz=3.1),
    ]
)


def _demo(args: argparse.Namespace) -> int:
    from qualify.control import OpenLoop
    from qualify.rig import Rig
    from qualify.sim import Scenario, simulate
    from qualify.units import DEG_PER_RAD

    scenario = Scenario(duration_s=args.duration_s, actuator="coupled", profile=DEMO_PROFILE)
    simulate(Rig(), OpenLoop(), Scenario(duration_s=0.01, profile=DEMO_PROFILE))  # warm-up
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


def _load_all(paths: list[Path]):
    from qualify.campaign.expand import expand
    from qualify.campaign.loader import load_campaign

    loaded = []
    for path in paths:
        campaign = load_campaign(path)
        loaded.append((campaign, expand(campaign)))
    names = [c.campaign.campaign.name for c, _ in loaded]
    for name in names:
        if names.count(name) > 1:
            raise QualifyError(f"two campaigns are named {name!r}: their outputs would collide")
    return loaded


def _validate(args: argparse.Namespace) -> int:
    for campaign, specs in _load_all(args.campaigns):
        print(f"{campaign.path}: ok, {len(specs)} run(s)")
    return EXIT_PASS


def _run(args: argparse.Namespace) -> int:
    from qualify.run.executor import run_campaign

    campaigns = _load_all(args.campaigns)  # everything is validated before anything runs
    jobs = args.jobs or os.cpu_count() or 1
    from qualify.run.dask_executor import SCHEDULER_ENV

    scheduler = args.scheduler or os.environ.get(SCHEDULER_ENV)
    status = EXIT_PASS
    for loaded, specs in campaigns:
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
        tally = f"{counts['pass']} pass, {counts['fail']} fail, {counts['error']} error{resumed}"
        elapsed = time.perf_counter() - start
        verdict = outcome.verdict.upper()
        print(f"{outcome.name}: {verdict} ({tally}; {elapsed:.1f} s) -> {outcome.folder}")
        if outcome.recording_error:
            print(
                f"qualify: warning: {outcome.name}: no campaign recording: "
                f"{outcome.recording_error}",
                file=sys.stderr,
            )
        if outcome.verdict != "pass":
            status = EXIT_FAIL
    from qualify.sinks.report import render_index

    print(f"reports: {render_index(args.out)}")
    return EXIT_PASS if args.exit_zero else status


def _judge(args: argparse.Namespace) -> int:
    from qualify.run.judge import judge_folder

    changed, verdict = judge_folder(args.folder, args.campaign)
    for line in changed:
        print(line)
    print(f"{args.folder}: {verdict.upper()} ({len(changed)} verdict(s) changed)")
    return EXIT_PASS if verdict == "pass" else EXIT_FAIL


def _view(args: argparse.Namespace) -> int:
    from qualify.sinks.recording import RECORDING_FILE, layout_file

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
    from qualify.sinks.report import render_campaign_report, render_index

    page = render_campaign_report(args.folder, jobs=args.jobs or os.cpu_count() or 1)
    render_index(args.folder.resolve().parent)
    print(f"{args.folder}: report written to {page}")
    return EXIT_PASS


def _schema(args: argparse.Namespace) -> int:
    if args.markdown:
        from qualify.campaign.reference import render_reference

        print(render_reference(), end="")
        return EXIT_PASS
    from qualify.campaign.schema import Campaign

    print(json.dumps(Campaign.model_json_schema(by_alias=True), indent=2))
    return EXIT_PASS


def _list(args: argparse.Namespace) -> int:
    from ruamel.yaml import YAML

    for path in sorted(SHIPPED.glob("*.yaml")):
        document = YAML(typ="safe").load(path.read_text()) or {}
        description = " ".join(str((document.get("campaign") or {}).get("description", "")).split())
        print(f"{path.relative_to(SHIPPED.parent)}: {description}")
    return EXIT_PASS


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qualify", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"qualify {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run campaigns and write their results")
    run.add_argument("campaigns", nargs="+", type=Path, metavar="CAMPAIGN.yaml")
    run.add_argument("--out", type=Path, default=Path("reports"), help="output folder (reports/)")
    run.add_argument("--jobs", type=int, default=None, help="worker processes (all cores)")
    run.add_argument("--resume", action="store_true", help="keep finished runs, do the rest")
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
    validate.add_argument("campaigns", nargs="+", type=Path, metavar="CAMPAIGN.yaml")
    validate.set_defaults(handler=_validate)

    judge = commands.add_parser("judge", help="re-evaluate stored runs against the criteria")
    judge.add_argument("folder", type=Path, metavar="DIR", help="<out>/<campaign>")
    judge.add_argument("--campaign", type=Path, help="campaign file (default: the one recorded)")
    judge.set_defaults(handler=_judge)

    report = commands.add_parser(
        "report", help="re-render a campaign's HTML report from its results"
    )
    report.add_argument("folder", type=Path, metavar="DIR", help="<out>/<campaign>")
    report.add_argument("--jobs", type=int, default=None, help="worker processes (all cores)")
    report.set_defaults(handler=_report)

    view = commands.add_parser("view", help="open a campaign's Rerun recording in the viewer")
    view.add_argument("folder", type=Path, metavar="DIR", help="<out>/<campaign>")
    view.add_argument("--run", help="open this run's own recording")
    view.add_argument("--port", type=int, default=9090, help="web viewer port without a display")
    view.set_defaults(handler=_view)

    schema = commands.add_parser("schema", help="print the campaign JSON Schema")
    schema.add_argument("--markdown", action="store_true", help="the authoring reference instead")
    schema.set_defaults(handler=_schema)
    commands.add_parser("list", help="list the shipped campaigns").set_defaults(handler=_list)

    demo = commands.add_parser("demo", help="one demonstration simulation of the rig")
    demo.add_argument("--duration-s", type=float, default=10.0, help="simulated time [s]")
    demo.set_defaults(handler=_demo)
    commands.add_parser("case-study", help="the seed's case study in numbers").set_defaults(
        handler=_case_study
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``qualify`` command."""
    args = _parser().parse_args(argv)
    if getattr(args, "jobs", None) is not None and args.jobs < 1:
        print("qualify: error: --jobs: expected a whole number >= 1", file=sys.stderr)
        return EXIT_INVALID
    try:
        return args.handler(args)
    except QualifyError as exc:
        print(f"qualify: error: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("qualify: interrupted; finished runs are kept (use --resume)", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (qualify ... | head): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_PASS


if __name__ == "__main__":
    sys.exit(main())
