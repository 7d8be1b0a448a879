"""How much of the machine a benchmark had.

- CPU time the hypervisor gave to other guests: on a shared VM a campaign's wall time
  swings with its neighbours' load. The kernel counts that time as *steal* in
  ``/proc/stat``; a figure measured with 20 % of the cores stolen is not the code's.
  :class:`StolenCPU` measures it over a stretch of code.
- Whether the two CPUs are two cores: :func:`paired_slowdown` times a compute-bound loop
  alone and on both CPUs at once. Two cores run it as fast together as alone (1.0); two
  hardware threads of one core share its execution units, and each runs it up to twice as
  long (2.0). Two workers then do at most the work of 2 / slowdown single runs.
"""

from __future__ import annotations

import os
import select
import time
from pathlib import Path

LOOP_STEPS = 100_000_000  # about 0.15 s alone on the development VM

_STAT = Path("/proc/stat")


def stolen_cpu_s() -> float | None:
    """CPU seconds stolen from this machine's cores since boot, summed (None off Linux)."""
    try:
        fields = _STAT.read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    if fields[0] != "cpu" or len(fields) < 9:
        return None
    return int(fields[8]) / os.sysconf("SC_CLK_TCK")


class StolenCPU:
    """``with StolenCPU() as s: ...``; then ``s.pct``: the percentage of the cores' time
    stolen over the block (None where the kernel does not say)."""

    def __enter__(self) -> StolenCPU:
        self.pct: float | None = None
        self._start = time.perf_counter(), stolen_cpu_s()
        return self

    def __exit__(self, *_: object) -> None:
        wall, stolen = time.perf_counter() - self._start[0], stolen_cpu_s()
        if stolen is not None and self._start[1] is not None and wall > 0:
            self.pct = 100 * (stolen - self._start[1]) / (wall * (os.cpu_count() or 1))


def _compute_bound_loop():
    """A loop of independent multiply-adds in registers (no memory traffic), compiled."""
    import numba

    @numba.njit(cache=False)
    def loop(n: int, x: float) -> float:
        s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
        for _ in range(n):
            s0 += x * 1.1
            s1 += x * 1.2
            s2 += x * 1.3
            s3 += x * 1.4
            s4 += x * 1.5
            s5 += x * 1.6
            s6 += x * 1.7
            s7 += x * 1.8
        return s0 + s1 + s2 + s3 + s4 + s5 + s6 + s7

    loop(10, 1.0)
    return loop


def _best_s(loop, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        loop(LOOP_STEPS, 1.0)
        best = min(best, time.perf_counter() - start)
    return best


def paired_slowdown() -> float | None:
    """How many times longer a compute-bound loop takes on CPU 0 while CPU 1 runs it too than
    on CPU 0 alone (1.0: two cores; up to 2.0: two hardware threads of one core). None on a
    machine without two CPUs to pin to. Takes about 2 s."""
    if not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2:
        return None
    cpus = sorted(os.sched_getaffinity(0))[:2]
    loop = _compute_bound_loop()
    mask = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {cpus[0]})
        alone = _best_s(loop)
        started, done = os.pipe(), os.pipe()
        child = os.fork()
        if child == 0:  # the loop on the other CPU, in short pieces, until told to stop
            try:
                os.sched_setaffinity(0, {cpus[1]})
                os.write(started[1], b"1")
                while not select.select([done[0]], [], [], 0)[0]:
                    loop(LOOP_STEPS // 20, 1.0)
            finally:
                os._exit(0)
        os.read(started[0], 1)
        together = _best_s(loop)  # every repeat while the other CPU is busy
        os.write(done[1], b"1")
        os.waitpid(child, 0)
        for end in (*started, *done):
            os.close(end)
    finally:
        os.sched_setaffinity(0, mask)
    return together / alone
