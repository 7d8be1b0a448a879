"""How much of the machine a benchmark had: CPU time the hypervisor gave to other guests.

On a shared VM a campaign's wall time swings with its neighbours' load. The kernel counts
that time as *steal* in ``/proc/stat``; a figure measured with 20 % of the cores stolen is
not the code's. :class:`StolenCPU` measures it over a stretch of code.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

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
