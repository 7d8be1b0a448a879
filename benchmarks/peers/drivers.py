"""Ways an engineer would integrate the reference loop without qualify.

- ``pure_python``: fixed-step RK4, one step per control period (the profile
  tabulated at the stage times first);
- ``scipy_solve_ivp``: ``scipy.integrate.solve_ivp`` stepping the plant between
  control samples (RK45 or LSODA, rtol 1e-7, atol 1e-9);
- ``python_control``: ``control.input_output_response`` of a nonlinear I/O
  system over each control period.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from benchmarks.peers import model


def pure_python(duration_s: float) -> dict[str, np.ndarray]:
    """Fixed-step RK4 in plain Python."""
    stage_t = np.arange(2 * round(duration_s / model.DT) + 1) * (model.DT / 2)
    angles = [model.command(t)[0] for t in stage_t.tolist()]

    def advance(x, v_q, t0, t1):
        j = round(2 * t0 / model.DT)
        h = t1 - t0
        th0, th1, th2 = angles[j], angles[j + 1], angles[j + 2]
        k1 = model.rhs(x, v_q, th0)
        k2 = model.rhs([a + h / 2 * b for a, b in zip(x, k1, strict=True)], v_q, th1)
        k3 = model.rhs([a + h / 2 * b for a, b in zip(x, k2, strict=True)], v_q, th1)
        k4 = model.rhs([a + h * b for a, b in zip(x, k3, strict=True)], v_q, th2)
        return [
            a + h / 6 * (p + 2 * q + 2 * r + s)
            for a, p, q, r, s in zip(x, k1, k2, k3, k4, strict=True)
        ]

    return model.run(advance, duration_s)


def scipy_solve_ivp(duration_s: float, method: str = "RK45") -> dict[str, np.ndarray]:
    """solve_ivp between control samples, the held voltage constant within each."""

    def advance(x, v_q, t0, t1):
        solution = solve_ivp(
            lambda t, y: model.rhs(y, v_q, model.motion(t)[0]),
            (t0, t1),
            x,
            method=method,
            rtol=1e-7,
            atol=1e-9,
        )
        return solution.y[:, -1].tolist()

    return model.run(advance, duration_s)


def python_control(duration_s: float) -> dict[str, np.ndarray]:
    """control.input_output_response of the plant as a nonlinear I/O system, per period."""
    import control

    plant = control.nlsys(
        lambda t, x, u, params: model.rhs(list(x), u[0], model.motion(t)[0]),
        None,
        inputs=1,
        outputs=6,
        states=6,
        name="loading_motor",
    )

    def advance(x, v_q, t0, t1):
        response = control.input_output_response(
            plant,
            [t0, t1],
            np.full((1, 2), v_q),
            X0=x,
            solve_ivp_kwargs={"rtol": 1e-7, "atol": 1e-9},
        )
        return list(response.states[:, -1])

    return model.run(advance, duration_s)
