"""The one decorator for compiled code: numba, no Python objects, cached on disk.

Strict IEEE arithmetic (no fast-math): fused multiply-adds or reassociation
would make results depend on the CPU and compiler, and the same campaign must
give the same numbers on every machine, local or Dask worker (fast-math
gained 4 % here, see docs/performance.md).
"""

from __future__ import annotations

from collections.abc import Callable

from numba import njit


def jit(function: Callable) -> Callable:
    """Compile ``function`` with numba, cached across processes."""
    return njit(cache=True)(function)
