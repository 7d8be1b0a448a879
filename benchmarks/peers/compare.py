"""Time the peers on the reference loop and check they agree with qualify (make bench).

Every peer's torque-tracking RMS and maximum error (after the first motion,
t >= 0.8 s) must agree with qualify's over the same horizon within 1 %, or the
benchmark fails: the comparison is of equals.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from benchmarks.peers import drivers
from qualify.control import AdaptiveFuzzySlidingMode
from qualify.loads import ProportionalLoad
from qualify.profiles import ManoeuvreProfile
from qualify.rig import Rig
from qualify.sim import Scenario, simulate

FULL_S = 10.0
AGREEMENT = 0.01
# (name, run(duration) -> signals, horizon simulated [s]); python-control is too slow for
# the full 10 s and is extrapolated linearly from its horizon, as the table says
PEERS: tuple[tuple[str, Callable, float], ...] = (
    ("pure Python RK4", drivers.pure_python, FULL_S),
    ("scipy solve_ivp RK45", lambda d: drivers.scipy_solve_ivp(d, "RK45"), FULL_S),
    ("scipy solve_ivp LSODA", lambda d: drivers.scipy_solve_ivp(d, "LSODA"), FULL_S),
    ("python-control input_output_response", drivers.python_control, 1.0),
)


def ours(duration_s: float) -> dict[str, np.ndarray]:
    """qualify on the same loop: prescribed actuator, manoeuvre, 10 Nm/deg, AFSMC, on the
    ideal-sensing rig (``Rig.ideal()``), the one the plainly written peers implement: no
    sensor models, delay or amplifier lag (they agree with it to about 1e-11 Nm)."""
    scenario = Scenario(
        duration_s=duration_s,
        actuator="prescribed",
        profile=ManoeuvreProfile(),
        load=ProportionalLoad(gradient_Nm_per_deg=10.0),
    )
    signals = simulate(Rig.ideal(), AdaptiveFuzzySlidingMode(), scenario).signals
    return {c: signals[c].to_numpy() for c in ("time_s", "torque_load_Nm", "torque_ref_Nm")}


def tracking(signals: dict[str, np.ndarray]) -> tuple[float, float]:
    """(RMS, max) of T_L - T_r for t >= 0.8 s [Nm]."""
    after = signals["time_s"] >= 0.8
    error = (signals["torque_load_Nm"] - signals["torque_ref_Nm"])[after]
    return float(np.sqrt(np.mean(error**2))), float(np.abs(error).max())


def compare() -> dict[str, dict[str, float]]:
    """Wall time per 10 s run of qualify and of each peer, their ratio, and the agreement."""
    ours(0.01)  # compiled
    walls = []
    for _ in range(5):  # the median of repeats, as for the single-run benchmark
        start = time.perf_counter()
        reference = ours(FULL_S)
        walls.append(time.perf_counter() - start)
    ours_wall = float(np.median(walls))
    table = {"qualify": {"wall_s_per_run": ours_wall, "horizon_s": FULL_S, "speedup": 1.0}}
    for name, run, horizon in PEERS:
        start = time.perf_counter()
        signals = run(horizon)
        wall = (time.perf_counter() - start) * FULL_S / horizon
        mine = tracking(reference) if horizon == FULL_S else tracking(ours(horizon))
        theirs = tracking(signals)
        agreement = max(abs(t / m - 1) for t, m in zip(theirs, mine, strict=True))
        table[name] = {
            "wall_s_per_run": wall,
            "horizon_s": horizon,
            "speedup": wall / ours_wall,
            "rms_error_Nm": theirs[0],
            "max_error_Nm": theirs[1],
            "agreement": agreement,
        }
        if agreement > AGREEMENT:
            raise SystemExit(
                f"peer {name!r} disagrees with qualify by {100 * agreement:.2f} % on torque "
                f"tracking ({theirs} vs {mine} Nm): not a comparison of equals"
            )
    return table
