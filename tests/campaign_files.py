"""Small campaign files for the tests (short runs, so the suite stays quick)."""

from __future__ import annotations

from pathlib import Path

# the campaigns the repository ships (make qualify runs them)
SHIPPED = sorted((Path(__file__).resolve().parent.parent / "campaigns").glob("*.yaml"))

SMALL = """\
campaign:
  name: small
  description: A short Monte Carlo campaign for the tests.
seed: 11
simulation: {{duration_s: {duration}, storage_rate_Hz: 1000}}
actuator: coupled
profiles:
  sine: {{type: sine, amplitude_deg: 4, frequency_Hz: 1.5}}
loads:
  spring: {{type: proportional, gradient_Nm_per_deg: 8}}
controllers:
  afsmc: {{type: afsmc}}
  pid: {{type: pid_ff}}
criteria:
  - {{id: TT-1, requirement: R-1, metric: torque_rms_pct, limit: 1.0, window: {{start_s: 0.2}}}}
  - {{id: TT-2, metric: torque_max_Nm, limit: 0.3 Nm, window: {{start_s: 0.2}}}}
  - {{id: PT-1, metric: position_max_deg, limit: 0.5 deg, window: {{start_s: 0.2}}}}
monte_carlo:
  runs: {runs}
  dispersions:
    rig.shaft.stiffness_Nm_per_rad: {{distribution: normal, sigma_pct: 10}}
    rig.friction.coulomb_Nm: {{distribution: uniform, low: 2.5, high: 2.9}}
"""


def write_small(
    folder: Path, runs: int = 3, duration: float = 0.5, name: str = "small.yaml"
) -> Path:
    """A campaign of 2 controllers x ``runs`` Monte Carlo draws."""
    path = folder / name
    path.write_text(SMALL.format(runs=runs, duration=duration))
    return path


# 16 short Monte Carlo runs of which a few fail TT-2, for the keep policy and the runs that
# record the tracking signals alone; ``second`` is the other criterion as "ID: metric, limit"
KEPT = """\
campaign: {{name: {name}}}
seed: 3
simulation: {{duration_s: 0.4}}
logging: {{rate_Hz: 200}}
keep: {keep}
actuator: coupled
profiles: {{sine: {{type: sine, amplitude_deg: 4, frequency_Hz: 2}}}}
loads: {{spring: {{type: proportional, gradient_Nm_per_deg: 8}}}}
controllers: {{afsmc: {{type: afsmc}}}}
criteria:
  - {{id: TT-2, metric: torque_max_Nm, limit: 0.3 Nm, window: {{start_s: {start_s}}}}}
  - {{id: {second_id}, metric: {metric}, limit: {limit}, window: {{start_s: 0.1}}}}
monte_carlo:
  runs: 16
  dispersions:
    rig.shaft.stiffness_Nm_per_rad: {{distribution: normal, sigma_pct: 20}}
"""


def kept_campaign(
    name: str, keep: str, second_id: str, metric: str, limit: str, start_s: float = 0.1
) -> str:
    """The text of the 16-run campaign ``name`` under ``keep``, TT-2 judged from ``start_s``
    and ``second_id`` on ``metric`` against ``limit``."""
    return KEPT.format(
        name=name, keep=keep, second_id=second_id, metric=metric, limit=limit, start_s=start_s
    )
