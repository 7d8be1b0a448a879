"""Plug-ins: Python modules a user loads with ``qualify --plugin`` to add to qualify.

A plug-in is a module (a ``.py`` file, or an importable module name) that, when
imported, registers what it adds: a metric (``qualify.evaluate.metrics.register_metric``),
an output of a campaign (``qualify.sinks.outputs.register_output``).
Every loaded plug-in is listed with its file's
SHA-256 in the provenance of the campaigns it serves, so a result names the code
that judged it. docs/extending.md has the recipes.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any

from qualify.errors import PluginError
from qualify.io.files import sha256_of

_LOADED: dict[str, dict[str, Any]] = {}  # by file path: module name, path, SHA-256
_FILE_MODULE = "qualify_plugin_"  # the module name of a plug-in loaded from its file


def load_plugin(spec: str) -> dict[str, Any]:
    """Import one plug-in: a path to a ``.py`` file, or a module name; once per process.
    Returns its provenance entry (module, file, SHA-256); a plug-in that cannot be found
    or fails to import is an input error naming it."""
    if spec.endswith(".py") or "/" in spec:
        path = Path(spec).expanduser().resolve()
        if not path.is_file():
            raise PluginError(f"--plugin {spec}: no such file")
        name = f"{_FILE_MODULE}{path.stem}"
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
        path, name = Path(module.__file__).resolve(), spec
    entry = _LOADED.setdefault(
        str(path), {"module": name, "file": str(path), "sha256": sha256_of(path)}
    )
    return dict(entry)


def load_plugins_of(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Load in this process the plug-ins of another's :func:`loaded_plugins` (a Dask worker
    loads the client's): each from its file, or by its module name when it was loaded so.
    Returns their entries here, in the same order (compare the SHA-256)."""
    return [
        load_plugin(entry["file"] if entry["module"].startswith(_FILE_MODULE) else entry["module"])
        for entry in entries
    ]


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
