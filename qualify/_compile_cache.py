"""Keep numba's on-disk compilation cache consistent with the source.

Numba invalidates a cached function when its own file changes, but not when a
function it calls (and inlined) in another module changes, so a stale kernel
could be loaded after an edit or an upgrade. We therefore point numba's cache
at a directory named after a hash of the sources compiled code can depend on:
every module that uses numba (or ``qualify.jit``) and every qualify module those
import, transitively (found by reading their import lines). A change to any of
them gives a fresh cache; a change elsewhere (campaigns, criteria, outputs, the
command line) keeps it. Inside that directory a function is found by its place in
the package (``qualify_sim`` for ``qualify/sim/``), not by numba's hash of its
absolute path, so the same sources elsewhere (an installed wheel, another clone)
read the code one of them compiled. Set NUMBA_CACHE_DIR yourself to override
both (numba's own layout then applies).
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

from numba.core import caching

_PACKAGE = Path(__file__).resolve().parent
_COMPILED = re.compile(r"^[ \t]*(?:from|import) (?:numba\b|qualify\.jit\b)", re.M)
_FROM = re.compile(r"^[ \t]*from (qualify(?:\.\w+)*) import (\([^)]*\)|[^\n]*)", re.M)
_IMPORT = re.compile(r"^[ \t]*import (qualify(?:\.\w+)*)", re.M)


def _imported(source: str) -> set[str]:
    """The qualify modules a source imports (``from qualify.x import y`` may import the
    module ``qualify.x.y``), with their parent packages."""
    modules = set(_IMPORT.findall(source))
    for module, names in _FROM.findall(source):
        modules.add(module)
        for name in re.sub(r"#[^\n]*", "", names).strip("()").split(","):
            name = name.split(" as ")[0].strip()
            if name:
                modules.add(f"{module}.{name}")
    parents = {".".join(m.split(".")[:i]) for m in modules for i in range(1, m.count(".") + 1)}
    return modules | parents


def package_sources(root: Path) -> list[Path]:
    """The Python modules under ``root``, in path order: its ``.py`` files but the hidden
    ones (an editor's lock or backup, ``.#name.py``, is not a module)."""
    return sorted(path for path in root.rglob("*.py") if not path.name.startswith("."))


def compiled_sources(package: Path = _PACKAGE) -> list[Path]:
    """The sources compiled code can depend on: modules using numba and what they import."""
    files = {}
    for path in package_sources(package):
        parts = path.relative_to(package.parent).with_suffix("").parts
        files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    texts = {path: path.read_text() for path in files.values()}
    pending = [path for path, text in texts.items() if "numba" in text or "jit" in text]
    pending = [path for path in pending if _COMPILED.search(texts[path])]
    found: set[Path] = set()
    while pending:
        path = pending.pop()
        if path not in found:
            found.add(path)
            pending += [files[m] for m in _imported(texts[path]) if m in files]
    return sorted(found)


def source_hash(package: Path = _PACKAGE) -> str:
    """SHA-256 (first 16 hex digits) over the compiled code's sources and their paths."""
    digest = hashlib.sha256()
    for path in compiled_sources(package):
        digest.update(str(path.relative_to(package)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


class PackageCacheLocator(caching.UserProvidedCacheLocator):
    """Where numba caches one of qualify's compiled functions: the source-keyed directory,
    in a folder named after the function's package (``qualify_sim``), wherever it is
    installed. Other files' functions are left to numba's own locators."""

    @classmethod
    def from_function(cls, py_func, py_file):
        if not Path(py_file).resolve().is_relative_to(_PACKAGE):
            return None
        return super().from_function(py_func, py_file)

    @classmethod
    def get_suitable_cache_subpath(cls, py_file: str) -> str:
        return "_".join(Path(py_file).resolve().parent.relative_to(_PACKAGE.parent).parts)


_LOCATORS = ",".join(
    [f"{__name__}.PackageCacheLocator"]
    + [f"{c.__module__}.{c.__qualname__}" for c in caching.CacheImpl._locator_classes]
)


_KEYED_BY = "QUALIFY_NUMBA_CACHE_KEY"  # set with the settings below: they are qualify's


def use_source_keyed_cache() -> None:
    """Set numba's cache directory to ``<user cache>/qualify/numba-<source hash>``, with
    qualify's functions cached by their place in the package.

    A NUMBA_CACHE_DIR the user set is left alone; one a qualify process exported (to its
    workers, or to another copy of qualify it started) is replaced by this copy's own.
    """
    if "NUMBA_CACHE_DIR" in os.environ and _KEYED_BY not in os.environ:
        return
    key = source_hash()
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    settings = {
        "NUMBA_CACHE_DIR": str(base / "qualify" / f"numba-{key}"),
        "NUMBA_CACHE_LOCATOR_CLASSES": _LOCATORS,
        _KEYED_BY: key,
    }
    os.environ.update(settings)
    from numba.core import config  # imported above: numba has read its environment already

    config.CACHE_DIR = settings["NUMBA_CACHE_DIR"]
    config.CACHE_LOCATOR_CLASSES = settings["NUMBA_CACHE_LOCATOR_CLASSES"]
