"""Plug-ins: Python modules a user loads with ``qualify --plugin`` to add to qualify.

A plug-in is a module (a ``.py`` file, or an importable module name) that, when
imported, registers what it adds: a metric (``qualify.evaluate.metrics.register_metric``),
an output of a campaign (``qualify.sinks.outputs.register_output``).
Every loaded plug-in is listed with its file's
SHA-256 in the provenance of the campaigns it serves, so a result names the code
that judged it. docs/extending.md has the recipes.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

from qualify.errors import PluginError
from qualify.io.files import sha256_of

_LOADED: dict[str, dict[str, Any]] = {}  # by file path: module name, path, SHA-256
_SOURCES: dict[str, str] = {}  # by file path: how it was loaded (its file, or a module name)


def load_plugin(spec: str) -> dict[str, Any]:
    """Import one plug-in: a path to a ``.py`` file, or a module name; once per process.
    Returns its provenance entry (module, file, SHA-256); a plug-in that cannot be found
    or fails to import is an input error naming it."""
    if spec.endswith(".py") or "/" in spec:
        path = Path(spec).expanduser().resolve()
        if not path.is_file():
            raise PluginError(f"--plugin {spec}: no such file")
        name, source = f"qualify_plugin_{path.stem}", str(path)
        if str(path) not in _LOADED:
            module_spec = importlib.util.spec_from_file_location(name, path)
            if module_spec is None or module_spec.loader is None:
                raise PluginError(f"--plugin {spec}: not a Python module")
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[name] = module
            try:
                _execute(spec, lambda: module_spec.loader.exec_module(module))
            except PluginError:
                del sys.modules[name]
                raise
    else:
        module = _execute(spec, lambda: importlib.import_module(spec))
        if getattr(module, "__file__", None) is None:
            raise PluginError(f"--plugin {spec}: the module has no file to hash")
        path, name, source = Path(module.__file__).resolve(), spec, spec
    entry = _LOADED.setdefault(
        str(path), {"module": name, "file": str(path), "sha256": sha256_of(path)}
    )
    _SOURCES.setdefault(str(path), source)
    return dict(entry)


def plugin_sources() -> list[tuple[str, str]]:
    """How to load each loaded plug-in again in another process (its file, resolved, or its
    module name) and its file's SHA-256, in the order they were loaded."""
    return [(_SOURCES[path], entry["sha256"]) for path, entry in _LOADED.items()]


def load_plugin_sources(sources: list[tuple[str, str]]) -> str | None:
    """Load another process's :func:`plugin_sources` here (a Dask worker loads the
    client's); what is wrong if one cannot be loaded or its file differs (None if none)."""
    for source, sha256 in sources:
        try:
            entry = load_plugin(source)
        except PluginError as exc:
            return f"{exc}; plug-ins must be on a path every Dask worker can read"
        if entry["sha256"] != sha256:
            return (
                f"plug-in {source}: this worker's ({entry['file']}, SHA-256 "
                f"{entry['sha256'][:12]}) is not the client's ({sha256[:12]}); a worker loads "
                "a plug-in once: give every worker the same file and restart the workers"
            )
    return None


def _execute(spec: str, load: Any) -> Any:
    try:
        return load()
    except PluginError:
        raise
    except Exception as exc:  # the plug-in's own failure: name it, not qualify
        raise PluginError(
            f"--plugin {spec}: importing it failed: {type(exc).__name__}: {exc}"
        ) from None


def loaded_plugins() -> list[dict[str, Any]]:
    """The plug-ins loaded in this process, in the order they were loaded."""
    return [dict(entry) for entry in _LOADED.values()]


def plugins_sha256() -> str:
    """One SHA-256 of the loaded plug-ins' files, whatever order they were loaded in (""
    when none is loaded). A run's record carries the digest of the plug-ins its values came
    from (those it was simulated with, or those of the ``qualify judge`` that re-judged it),
    so ``--resume`` simulates again the runs of other plug-ins (an edited controller,
    friction model or metric) instead of mixing their numbers."""
    if not _LOADED:
        return ""
    digest = hashlib.sha256()
    for sha256 in sorted(entry["sha256"] for entry in _LOADED.values()):
        digest.update(sha256.encode())
    return digest.hexdigest()
