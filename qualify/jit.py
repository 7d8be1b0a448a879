"""The one decorator for compiled code: numba, no Python objects, cached on disk.

Strict IEEE arithmetic (no fast-math): fused multiply-adds or reassociation
would make results depend on the CPU and compiler, and the same campaign must
give the same numbers on every machine, local or Dask worker (fast-math
gained 4 % here, see docs/performance.md).
"""

from __future__ import annotations

import types
from collections.abc import Callable

from qualify._compile_cache import use_source_keyed_cache

use_source_keyed_cache()  # before numba compiles anything: every compiled function comes from here

from numba import njit  # noqa: E402
from numba.core import cgutils  # noqa: E402
from numba.extending import intrinsic  # noqa: E402


def jit(function: Callable) -> Callable:
    """Compile ``function`` with numba, cached across processes if it is qualify's own.

    Compiled callers inline it (numba IR inlining, so that reference counting
    between caller and callee can be pruned). Functions of other modules (a
    plug-in kind's step, ``docs/extending.md``) are not cached on disk: they
    are inlined into a loop compiled in the process (:func:`uncached`), and
    their cache folders would only litter qualify's cache.
    """
    own = function.__module__.split(".")[0] == "qualify"
    return njit(cache=own, inline="always")(function)


_UNCACHED: dict[Callable, Callable] = {}


def uncached(function: Callable) -> Callable:
    """The compiled ``function`` (made with :func:`jit`) again, without the on-disk cache.

    For arguments whose types are defined outside qualify (a plug-in kind's
    record, ``docs/extending.md``): numba's cache index names every argument
    type it was compiled for, and unpickling it in a process that cannot
    import that type's module would fail for every signature. The twin is
    compiled once a process for each signature; what it calls is inlined as
    usual.
    """
    twin = _UNCACHED.get(function)
    if twin is None:
        twin = _UNCACHED[function] = njit(function.py_func)
    return twin


_REBOUND: dict[tuple, Callable] = {}


def rebound(function: Callable, **names: Callable) -> Callable:
    """An uncached twin of the compiled ``function`` in which the global ``name`` means
    another compiled function (inlined as usual): a plug-in's step where the source
    calls the built-in one. Compiled once a process for each signature."""
    key = (function, *sorted(names.items(), key=lambda item: item[0]))
    twin = _REBOUND.get(key)
    if twin is None:
        source = function.py_func
        scope = {**source.__globals__, **names}
        copy = types.FunctionType(
            source.__code__, scope, source.__name__, source.__defaults__, source.__closure__
        )
        copy.__qualname__ = source.__qualname__
        twin = _REBOUND[key] = njit(copy)
    return twin


@intrinsic
def borrowed(typingctx, array):
    """A view of ``array`` without reference counting; the caller must keep ``array`` alive.

    numba counts references to an array atomically each time a compiled
    function binds it, and in the time loop that cost a third of every step.
    A borrowed view (no memory-info pointer) turns those into no-ops; views
    sliced from it are borrowed too.
    """

    def codegen(context, builder, signature, args):
        view = context.make_array(signature.args[0])(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        return view._getvalue()

    return array(array), codegen
