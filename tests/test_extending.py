"""The plug-in contract of docs/extending.md: kinds and outputs added from outside the package.

A temporary module (written here, imported like a user's) adds a torque
controller kind (proportional on the torque error) and a friction model kind
(viscous only) without editing qualify; simulate() runs each, and the
numbers are checked exactly against what the kinds compute. The registry's
checks (unique numbers and names, plain records, bundle slots, field counts)
are checked on modules that break them. Recipe 3's metric (loaded with
`qualify --plugin`) and recipe 4's sink (a CSV of every run's criteria), their
code read from docs/extending.md itself, run through a campaign and a
re-judgement.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
import textwrap
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from qualify.campaign.expand import expand
from qualify.campaign.loader import load_campaign
from qualify.control import PidFeedforward
from qualify.control.dispatch import ControllerBundle, builtin_controller_step, controller_argument
from qualify.control.interface import CONTROLLERS, N_MEASUREMENTS
from qualify.kinds import KindError, make_record
from qualify.loads.calculators import ProportionalLoad
from qualify.profiles.synthetic import SineProfile
from qualify.rig import Rig
from qualify.rig.friction import (
    FRICTION,
    FrictionBundle,
    builtin_friction_step,
    friction_argument,
)
from qualify.run.executor import run_campaign
from qualify.run.judge import judge_folder
from qualify.sim import Scenario, SimOptions, simulate
from qualify.sim.signals import TRACKING_SIGNALS
from qualify.sinks.outputs import output_files, register_output, unregister_output
from tests.campaign_files import write_small

ROOT = Path(__file__).resolve().parent.parent

PLUGIN = '''
from typing import ClassVar, Literal, NamedTuple

from pydantic import Field

from qualify.control.dispatch import register_controller
from qualify.control.interface import M_TORQUE, M_TORQUE_REF, TorqueController
from qualify.fields import NonNegative, Positive
from qualify.jit import jit
from qualify.kinds import make_record
from qualify.numerics import clamp
from qualify.rig.friction import FrictionModel, register_friction


class ProportionalRecord(NamedTuple):
    kp: float  # [V/Nm]
    u_max: float  # [V]


class Proportional(TorqueController):
    """u = clamp(kp (T_r - T_measured), limit)."""

    type: Literal["proportional"] = "proportional"
    kp_V_per_Nm: NonNegative = Field(0.1, description="Proportional gain [V/Nm].")
    output_limit_V: Positive = Field(30.0, description="Clamp on u [V].")

    kind: ClassVar[int] = 100
    record: ClassVar[type] = ProportionalRecord
    diagnostics: ClassVar[tuple[str, ...]] = ("torque_error_Nm",)

    def parameters(self, control_period_s):
        return make_record(ProportionalRecord, kp=self.kp_V_per_Nm, u_max=self.output_limit_V)


@jit
def proportional_step(p, state, measurement, diagnostics):
    e = measurement[M_TORQUE_REF] - measurement[M_TORQUE]
    diagnostics[0] = e
    return clamp(p.kp * e, p.u_max)


register_controller(Proportional, proportional_step)


class ViscousRecord(NamedTuple):
    viscous: float  # [Nm s/rad]


class ViscousFriction(FrictionModel):
    """T_f = B_f v: no Coulomb level, no state."""

    model: Literal["viscous"] = "viscous"
    viscous_Nm_s_per_rad: NonNegative = 0.5

    kind: ClassVar[int] = 100
    record: ClassVar[type] = ViscousRecord

    def parameters(self):
        return make_record(ViscousRecord, viscous=self.viscous_Nm_s_per_rad)


@jit
def viscous_step(r, v, z):
    return 0.0, r.viscous * v


register_friction(ViscousFriction, viscous_step)
'''


def _import(path: Path, source: str, name: str):
    path.write_text(textwrap.dedent(source))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The example kinds, imported from a file outside the package; unregistered after."""
    module = _import(tmp_path_factory.mktemp("plugin") / "my_kinds.py", PLUGIN, "my_kinds")
    yield module
    CONTROLLERS.unregister(100)
    FRICTION.unregister(100)
    del sys.modules["my_kinds"]


SCENARIO = Scenario(
    duration_s=0.5,
    actuator="coupled",
    profile=SineProfile(amplitude_deg=5.0, frequency_Hz=3.0),
    load=ProportionalLoad(gradient_Nm_per_deg=10.0),
)


@pytest.fixture(scope="module")
def plugin_run(plugin):
    """The plug-in controller on the realistic rig (the loop compiled with its step)."""
    return simulate(Rig(), plugin.Proportional(kp_V_per_Nm=0.2, output_limit_V=0.3), SCENARIO)


@pytest.fixture(scope="module")
def friction_run(plugin):
    """A built-in controller on the rig with the plug-in friction model (the loop compiled
    in this process for its record)."""
    rig = Rig().model_copy(update={"friction": plugin.ViscousFriction(viscous_Nm_s_per_rad=0.5)})
    return simulate(rig, PidFeedforward(), SCENARIO)


def test_a_plugin_controller_runs_through_simulate(plugin_run) -> None:
    """Recipe 1: the loop ran the plug-in's step, sample for sample."""
    sig = plugin_run.signals
    error = sig.torque_ref_Nm.to_numpy() - sig.torque_meas_Nm.to_numpy()
    assert np.array_equal(sig.ctrl_torque_error_Nm.to_numpy(), error)
    assert np.array_equal(sig.u_V.to_numpy(), np.clip(0.2 * error, -0.3, 0.3))
    assert (sig.u_V.abs() == 0.3).any()  # the clamp acted: the step is the one registered
    assert sig.torque_load_Nm.abs().max() > 10.0  # and it loaded the actuator


def test_the_plugin_controllers_loop_records_the_tracking_signals_alone_the_same(
    plugin, plugin_run
) -> None:
    """Its twin of the loop is compiled for either recording (the recording's type)."""
    controller = plugin.Proportional(kp_V_per_Nm=0.2, output_limit_V=0.3)
    lean = simulate(Rig(), controller, SCENARIO, SimOptions(signals="tracking")).signals
    assert list(lean.columns) == list(TRACKING_SIGNALS)
    for column in TRACKING_SIGNALS:
        assert np.array_equal(lean[column], plugin_run.signals[column]), column


def test_a_plugin_friction_model_runs_through_simulate(friction_run) -> None:
    """Recipe 2: the plant integrated the plug-in's friction, and its energy balances."""
    sig = friction_run.signals
    assert np.array_equal(sig.friction_Nm.to_numpy(), 0.5 * sig.omega_m_rad_s.to_numpy())
    assert sig.friction_Nm.abs().max() > 0.01
    assert (sig.bristle_z_rad == 0.0).all()
    energy = friction_run.energy
    assert energy.friction_J > 0.0
    assert abs(energy.residual_J) < 1e-3 * energy.electrical_in_J


def test_plugins_reach_the_kernel_as_their_records(plugin) -> None:
    controller = plugin.Proportional()
    assert isinstance(controller_argument(controller, 1e-4), plugin.ProportionalRecord)
    assert isinstance(friction_argument(plugin.ViscousFriction()), plugin.ViscousRecord)
    disabled = plugin.ViscousFriction(enabled=False)
    assert isinstance(friction_argument(disabled), FrictionBundle)  # off: the idle bundle


def test_every_builtin_kind_has_its_branch_in_the_compiled_switch() -> None:
    """The switches return NaN (controllers) or no torque (friction) for a kind without one."""
    from qualify.control import AdaptiveFuzzySlidingMode, OpenLoop, PidFeedforward, SlidingMode
    from qualify.rig.friction import CoulombViscousFriction, LuGreFriction

    measurement = np.full(N_MEASUREMENTS, 0.5)
    for controller in (
        AdaptiveFuzzySlidingMode(),
        SlidingMode(),
        PidFeedforward(),
        OpenLoop(offset_V=1.0),
    ):
        bundle = controller_argument(controller, 1e-4)
        assert isinstance(bundle, ControllerBundle)
        state = controller.initial_state()
        diagnostics = np.zeros(len(controller.diagnostics))
        u = builtin_controller_step(bundle, state, measurement, diagnostics)
        assert np.isfinite(u) and u != 0.0, type(controller).__name__
    assert {k.number for k in CONTROLLERS.kinds() if k.slot} == {0, 1, 2, 3}
    for model in (LuGreFriction(), CoulombViscousFriction()):
        _, torque = builtin_friction_step(friction_argument(model), 1.0, 0.0)
        assert torque > 1.0, model.model
    assert {k.name for k in FRICTION.kinds() if k.slot} == {"lugre", "coulomb_viscous"}


BAD_KINDS = {
    "duplicate_number": (
        "class R(NamedTuple):\n    kp: float\n"
        "class Dup(TorqueController):\n"
        "    type: Literal['dup'] = 'dup'\n    kind: ClassVar[int] = 3\n"
        "    record: ClassVar[type] = R\n"
        "register_controller(Dup, step)\n",
        r"controller kind number 3 is already taken by 'pid_ff' "
        r"\(qualify\.control\.pid\.PidFeedforward\)",
    ),
    "duplicate_name": (
        "class R(NamedTuple):\n    kp: float\n"
        "class Dup(TorqueController):\n"
        "    type: Literal['afsmc'] = 'afsmc'\n    kind: ClassVar[int] = 101\n"
        "    record: ClassVar[type] = R\n"
        "register_controller(Dup, step)\n",
        r"the name 'afsmc' is already taken by controller kind 1",
    ),
    "array_field": (
        "class R(NamedTuple):\n    gains: np.ndarray\n"
        "class Arr(TorqueController):\n"
        "    type: Literal['arr'] = 'arr'\n    kind: ClassVar[int] = 102\n"
        "    record: ClassVar[type] = R\n"
        "register_controller(Arr, step)\n",
        r"R\.gains: field type .* is not float, int, bool, a record",
    ),
    "not_a_record": (
        "class Vec(TorqueController):\n"
        "    type: Literal['vec'] = 'vec'\n    kind: ClassVar[int] = 103\n"
        "    record: ClassVar[type] = np.ndarray\n"
        "register_controller(Vec, step)\n",
        r"the parameter record must be a typing\.NamedTuple class",
    ),
    "no_such_slot": (
        "class R(NamedTuple):\n    kp: float\n"
        "class Slot(TorqueController):\n"
        "    type: Literal['slot'] = 'slot'\n    kind: ClassVar[int] = 104\n"
        "    record: ClassVar[type] = R\n"
        "register_controller(Slot, step, slot='mine')\n",
        r"ControllerBundle has no slot 'mine' .*add one in qualify/control/dispatch\.py",
    ),
    "wrong_length": (
        "class R(NamedTuple):\n    kp: float\n    u_max: float\n"
        "class Short(TorqueController):\n"
        "    type: Literal['short'] = 'short'\n    kind: ClassVar[int] = 106\n"
        "    record: ClassVar[type] = R\n"
        "    def parameters(self, control_period_s):\n        return make_record(R, 0.1)\n"
        "register_controller(Short, step)\n",
        r"its defaults do not build a record: R: expected 2 values \(kp, u_max\), got 1",
    ),
    "wrong_record": (
        "class R(NamedTuple):\n    kp: float\n"
        "class S(NamedTuple):\n    kp: float\n"
        "class Other(TorqueController):\n"
        "    type: Literal['other'] = 'other'\n    kind: ClassVar[int] = 107\n"
        "    record: ClassVar[type] = R\n"
        "    def parameters(self, control_period_s):\n        return make_record(S, 0.1)\n"
        "register_controller(Other, step)\n",
        r"its parameters are a S, not its record R",
    ),
    "no_parameters": (
        "class R(NamedTuple):\n    kp: float\n"
        "class Lazy(TorqueController):\n"
        "    type: Literal['lazy'] = 'lazy'\n    kind: ClassVar[int] = 108\n"
        "    record: ClassVar[type] = R\n"
        "register_controller(Lazy, step)\n",
        r"define parameters\(\), which builds its record",
    ),
    "shared_plugin_record": (
        "from qualify.control.pid import PidRecord\n"
        "class Share(TorqueController):\n"
        "    type: Literal['share'] = 'share'\n    kind: ClassVar[int] = 105\n"
        "    record: ClassVar[type] = PidRecord\n"
        "register_controller(Share, step)\n",
        r"a plug-in's record type names its step, so it must be its own",
    ),
}
BAD_HEADER = (
    "from typing import ClassVar, Literal, NamedTuple\n"
    "import numpy as np\n"
    "from qualify.control.dispatch import register_controller\n"
    "from qualify.control.interface import TorqueController\n"
    "from qualify.jit import jit\n"
    "from qualify.kinds import make_record\n"
    "@jit\ndef step(p, state, measurement, diagnostics):\n    return 0.0\n"
)


@pytest.mark.parametrize("case", sorted(BAD_KINDS))
def test_a_bad_kind_raises_when_its_module_is_imported(case, tmp_path) -> None:
    body, message = BAD_KINDS[case]
    before = [k.number for k in CONTROLLERS.kinds()]
    with pytest.raises(KindError, match=message):
        _import(tmp_path / f"bad_{case}.py", BAD_HEADER + body, f"bad_{case}")
    assert [k.number for k in CONTROLLERS.kinds()] == before  # nothing half-registered


class Pair(NamedTuple):
    gain: float
    steps: int


def test_records_are_built_with_their_fields_checked() -> None:
    assert make_record(Pair, 2, 3.0) == Pair(2.0, 3)
    assert type(make_record(Pair, 2, 3.0).gain) is float  # one numba type, no recompiles
    with pytest.raises(KindError, match=r"Pair: expected 2 values \(gain, steps\), got 3"):
        make_record(Pair, 1.0, 2, 3)
    with pytest.raises(KindError, match=r"missing fields \['steps'\]"):
        make_record(Pair, gain=1.0)
    with pytest.raises(KindError, match=r"unknown fields \['gian'\]"):
        make_record(Pair, gian=1.0, steps=2)
    with pytest.raises(KindError, match=r"Pair\.gain: expected a finite number"):
        make_record(Pair, float("nan"), 2)
    with pytest.raises(KindError, match=r"Pair\.steps: expected a whole number"):
        make_record(Pair, 1.0, 2.5)


BIAS_CAMPAIGN = """\
campaign: {name: bias, description: A plug-in metric judged in a campaign.}
simulation: {duration_s: 0.6}
actuator: coupled
profiles: {sine: {type: sine, amplitude_deg: 3, frequency_Hz: 2}}
loads: {spring: {type: proportional, gradient_Nm_per_deg: 8}}
controllers: {afsmc: {type: afsmc}}
criteria:
  - {id: TB-1, metric: torque_bias_Nm, limit: 50 mNm, window: {start_s: 0.2}}
  - {id: TT-1, metric: torque_rms_pct, limit: 5, window: {start_s: 0.2}}
"""


def test_a_plugin_metric_is_judged_in_a_campaign(tmp_path: Path, capsys) -> None:
    """Recipe 3: a metric from a module loaded with --plugin, through run, judge, report."""
    import hashlib
    import json

    import pandas as pd

    from qualify.cli import main
    from qualify.evaluate.metrics import METRICS

    plugin = tmp_path / "bias_metric.py"
    plugin.write_text(_recipe_code("Recipe 3"))  # the module as docs/extending.md gives it
    campaign = tmp_path / "bias.yaml"
    campaign.write_text(BIAS_CAMPAIGN)
    out = tmp_path / "out"
    try:
        assert main(["validate", str(campaign)]) == 2  # without the plug-in: refused
        assert "unknown metric 'torque_bias_Nm'" in capsys.readouterr().err
        argv = ["--plugin", str(plugin), "run", str(campaign), "--out", str(out)]
        assert main([*argv, "--jobs", "2", "--no-rerun"]) == 0
        folder = out / "bias"
        document = json.loads((folder / "results.json").read_text())
        (run,) = document["runs"]
        signals = pd.read_parquet(folder / "runs" / run["id"] / "signals.parquet")
        window = signals[signals.time_s >= 0.2 - 1e-12]
        expected = abs(float((window.torque_meas_Nm - window.torque_ref_Nm).mean()))
        bias = next(c for c in run["criteria"] if c["id"] == "TB-1")
        assert bias["value"] == pytest.approx(expected, rel=1e-12) and expected > 0
        assert (bias["unit"], bias["limit"], bias["verdict"]) == ("Nm", 0.05, "pass")
        (loaded,) = document["provenance"]["plugins"]
        assert loaded["sha256"] == hashlib.sha256(plugin.read_bytes()).hexdigest()
        assert "torque_bias_Nm" in (folder / "index.html").read_text()
        capsys.readouterr()
        assert main(["--plugin", str(plugin), "judge", str(folder), "--jobs", "1"]) == 0
        judged = json.loads((folder / "results.json").read_text())
        assert judged["runs"][0]["criteria"] == run["criteria"]
        assert judged["provenance"]["judgements"][0]["plugins"] == [loaded]
        twice = tmp_path / "twice.py"
        twice.write_text(plugin.read_text())
        assert main(["--plugin", str(twice), "validate", str(campaign)]) == 2
        error = capsys.readouterr().err
        assert f"--plugin {twice}" in error and "'torque_bias_Nm': the name is taken" in error
        assert main(["--plugin", str(tmp_path / "none.py"), "list"]) == 2
        assert "no such file" in capsys.readouterr().err
    finally:
        METRICS.pop("torque_bias_Nm", None)


def _recipe_code(title: str) -> str:
    """The first Python block of a recipe in docs/extending.md, as a reader copies it."""
    section = (ROOT / "docs" / "extending.md").read_text().split(f"## {title}", 1)[1]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.fixture
def criteria_sink(tmp_path):
    """Recipe 4's module, imported from a file outside the package; unregistered after."""
    module = _import(tmp_path / "my_sink.py", _recipe_code("Recipe 4"), "my_sink")
    yield module
    unregister_output("criteria.csv")
    del sys.modules["my_sink"]


def _criteria_rows(folder: Path) -> tuple[list[list[str]], list[list[str]]]:
    """criteria.csv's rows, and the rows results.json says it should hold."""
    with (folder / "criteria.csv").open(newline="") as handle:
        written = list(csv.reader(handle))
    document = json.loads((folder / "results.json").read_text())
    keys = ("metric", "value", "limit", "margin", "unit", "verdict")
    expected = [
        [run["id"], c["id"], *("" if c[k] is None else str(c[k]) for k in keys)]
        for run in document["runs"]
        for c in run["criteria"]
    ]
    return written, expected


def test_a_sink_writes_its_output_for_every_campaign_and_judgement(
    tmp_path: Path, criteria_sink
) -> None:
    """Recipe 4: run and judge write the registered output from the results document."""
    assert output_files() == ["junit.xml", "criteria.csv", "results.json"]
    path = write_small(tmp_path, runs=1, duration=0.3)
    loaded = load_campaign(path)
    run_campaign(loaded, expand(loaded), tmp_path / "out", progress=False, rerun=False)
    folder = tmp_path / "out" / "small"
    written, expected = _criteria_rows(folder)
    assert written[0] == list(criteria_sink.COLUMNS)
    assert written[1:] == expected and len(expected) == 2 * 3  # 2 runs x 3 criteria
    assert {row[-1] for row in written[1:] if row[1] == "PT-1"} == {"fail"}  # 0.52 deg

    path.write_text(path.read_text().replace("limit: 0.5 deg", "limit: 1 deg"))
    judge_folder(folder, path)
    written, expected = _criteria_rows(folder)
    assert written[1:] == expected  # written again, after results.json agreed
    assert {row[-1] for row in written[1:] if row[1] == "PT-1"} == {"pass"}


def test_an_output_needs_a_file_name_of_its_own() -> None:
    def write(path, document):
        pass

    for name in ("results.json", "junit.xml", "runs", "../x.csv", "a/b.csv", ".hidden", ""):
        with pytest.raises(ValueError, match="output"):
            register_output(name, write)
    assert output_files() == ["junit.xml", "results.json"]


def test_resume_simulates_again_the_runs_of_an_edited_plugin(tmp_path: Path) -> None:
    """A run records the digest of the plug-ins it was simulated with; --resume keeps it
    under the same plug-ins and simulates it again under edited ones. Each step is its own
    process: a process loads a plug-in once, as a user's successive commands do."""
    import hashlib
    import json
    import subprocess

    plugin = tmp_path / "bias_metric.py"
    plugin.write_text(_recipe_code("Recipe 3"))
    campaign = tmp_path / "bias.yaml"
    campaign.write_text(BIAS_CAMPAIGN)
    out = tmp_path / "out"
    qualify = str(Path(sys.executable).with_name("qualify"))

    def run(*extra: str) -> tuple[str, dict]:
        argv = ["--plugin", str(plugin), "run", str(campaign), "--out", str(out), "--no-rerun"]
        done = subprocess.run(
            [qualify, *argv, *extra],
            capture_output=True,
            text=True,
            cwd=tmp_path,
        )
        assert done.returncode == 0, done.stderr
        (record,) = json.loads((out / "bias" / "results.json").read_text())["runs"]
        return done.stdout, record

    def digest() -> str:  # of the one plug-in loaded: its file's SHA-256, hashed
        file_sha256 = hashlib.sha256(plugin.read_bytes()).hexdigest()
        return hashlib.sha256(file_sha256.encode()).hexdigest()

    _, record = run()
    assert record["plugins_sha256"] == digest()
    resumed, again = run("--resume")
    assert "1 resumed" in resumed and again == record
    plugin.write_text(plugin.read_text() + "\n# edited\n")
    edited, rerun = run("--resume")
    assert "resumed" not in edited
    assert rerun["plugins_sha256"] == digest() != record["plugins_sha256"]
    # judged under another version, the runs' values are of it: resume keeps them under it
    plugin.write_text(plugin.read_text() + "\n# edited again\n")
    judge = [qualify, "--plugin", str(plugin), "judge", str(out / "bias"), "--jobs", "1"]
    assert subprocess.run(judge, capture_output=True, cwd=tmp_path).returncode == 0
    (judged,) = json.loads((out / "bias" / "results.json").read_text())["runs"]
    assert judged["plugins_sha256"] == digest() != rerun["plugins_sha256"]
    kept, _ = run("--resume")
    assert "1 resumed" in kept
