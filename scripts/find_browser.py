"""Find a Chromium for the report tests, installing one only when it must; one line says which.

In order: the system's Chromium or Chrome on PATH, Playwright's own browser
cache, ``apt-get install chromium`` when root with apt, else ``python -m
playwright install chromium``. ``make test`` runs this before pytest; the
tests look the browser up with :func:`find_browser` (no install).

    python scripts/find_browser.py      # prints "browser: <path> (<where from>)"
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

SYSTEM = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
# Inside Playwright's cache: full Chromium (chrome-linux, chrome-linux64), or its headless shell.
CACHED = ("chromium-*/chrome-linux*/chrome", "chromium_headless_shell-*/chrome-linux*/*shell")


def playwright_cache() -> Path:
    """Where Playwright keeps its browsers (``PLAYWRIGHT_BROWSERS_PATH`` or its default)."""
    configured = os.environ.get("PLAYWRIGHT_BROWSERS_PATH")
    if configured and configured != "0":
        return Path(configured)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "ms-playwright"


def find_browser() -> tuple[str, str] | None:
    """(executable, where it was found) of the first browser present, or None."""
    for name in SYSTEM:
        found = shutil.which(name)
        if found:
            return found, "the system's"
    cache = playwright_cache()
    for pattern in CACHED:
        for found in sorted(cache.glob(pattern), reverse=True):  # the newest revision first
            if os.access(found, os.X_OK):
                return str(found), "Playwright's cache"
    return None


def _install(command: list[str], env: dict[str, str] | None = None) -> bool:
    print(f"browser: none found; running {' '.join(command)}", file=sys.stderr)
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    if done.returncode != 0:
        said = [line.strip() for line in (done.stdout + done.stderr).splitlines() if line.strip()]
        errors = [line for line in said if "error" in line.lower()] or said or [done.returncode]
        print(f"browser: {' '.join(command[:3])} failed: {errors[-1]}", file=sys.stderr)
    return done.returncode == 0


def install() -> None:
    """Install Chromium: with apt-get when root with apt, else Playwright's download."""
    if os.geteuid() == 0 and shutil.which("apt-get"):
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        if _install(["apt-get", "update", "-qq"], env):
            _install(["apt-get", "install", "-y", "-qq", "chromium"], env)
        return
    _install([sys.executable, "-m", "playwright", "install", "chromium"])


def main() -> int:
    """Print one line: the browser found (after an install if needed) or what to run."""
    found = find_browser()
    if found is None:
        install()
        found = find_browser()
    if found is None:
        print(
            "browser: none found; the report tests will be skipped (failed in CI): install "
            f"chromium, or run {sys.executable} -m playwright install chromium"
        )
        return 0
    print(f"browser: {found[0]} ({found[1]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
