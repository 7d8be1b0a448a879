"""Keep numba's on-disk compilation cache consistent with the source.

Numba invalidates a cached function when its own file changes, but not when a
function it calls (and inlined) in another module changes, so a stale kernel
could be loaded after an edit or an upgrade. We therefore point numba's cache
at a directory named after a hash of all of qualify's sources: any change to
any module gives a fresh cache. Set NUMBA_CACHE_DIR yourself to override.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) over the package's Python sources and their paths."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(str(path.relative_to(_PACKAGE)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def use_source_keyed_cache() -> None:
    """Set numba's cache directory to ``<user cache>/qualify/numba-<source hash>``."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    cache_dir = str(base / "qualify" / f"numba-{source_hash()}")
    os.environ["NUMBA_CACHE_DIR"] = cache_dir
    if "numba" in sys.modules:  # imported before us: its config has been read already
        from numba.core import config

        config.CACHE_DIR = cache_dir
