"""One writer per campaign output folder: ``run``, ``judge`` and ``report`` take a lock."""

from __future__ import annotations

import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from qualify.errors import OutputError
from qualify.sinks.results import now_utc


@contextmanager
def folder_lock(folder: Path, command: str) -> Iterator[None]:
    """Hold ``<out>/.<campaign>.lock`` while ``command`` writes ``folder``; refuse (exit 2),
    saying who holds it, when another qualify does. The kernel releases the lock when
    its holder ends, however it ends."""
    path = folder.parent / f".{folder.name}.lock"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = path.open("a+", encoding="utf-8")
    except OSError as exc:
        where = Path(exc.filename or path)
        if where.exists() and not where.is_dir():
            raise OutputError(f"{where}: expected a folder for the outputs, found a file") from None
        raise OutputError(f"{where}: cannot write here ({exc.strerror})") from None
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another qualify"
            raise OutputError(
                f"{folder}: in use by {holder}; one qualify run, judge or report at a time "
                "writes a campaign's folder"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(
            f"qualify {command} (pid {os.getpid()} on {socket.gethostname()}, since {now_utc()})\n"
        )
        handle.flush()
        try:
            yield
        finally:
            handle.truncate(0)
            fcntl.flock(handle, fcntl.LOCK_UN)
