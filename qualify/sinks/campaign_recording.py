"""The campaign's Rerun recording: the runs' recordings merged, in run order, into one file.

The runs' ``.rrd`` files are piped, as each finishes and in the campaign's
run order, through ``rerun rrd filter`` (a child process that dies with
qualify) behind the campaign's blueprint; a writer thread copies its output
to ``<campaign>.rrd`` while hashing it, and lets the pages of files already
passed on go from the page cache.
"""

from __future__ import annotations

import collections
import contextlib
import fcntl
import hashlib
import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

from qualify.processes import die_with_parent

PIPE_BYTES = 1 << 20  # Linux's default limit for an unprivileged pipe
DROP_BEHIND = 16  # recordings passed on before their cached pages are let go (written back)
RELEASE_BYTES = 64 << 20  # the campaign file's pages are let go every this many bytes
# Linux can copy a file into a pipe inside the kernel; elsewhere sendfile wants a socket
ZERO_COPY = sys.platform.startswith("linux") and hasattr(os, "sendfile")


def _send_file(path: Path, pipe: int) -> None:
    """Copy a file into a pipe (inside the kernel where it can: no copy through this process)."""
    with path.open("rb") as source:
        if ZERO_COPY:
            remaining = os.fstat(source.fileno()).st_size
            while remaining > 0:
                sent = os.sendfile(pipe, source.fileno(), None, remaining)
                if sent == 0:
                    break  # the file shrank while being sent; what was there has passed
                remaining -= sent
        else:
            for block in iter(lambda: source.read(PIPE_BYTES), b""):
                view = memoryview(block)
                while view:
                    view = view[os.write(pipe, view) :]


def _release_file_cache(path: Path) -> None:
    """:func:`_release_cache` of the file at ``path`` (nothing if it cannot be opened)."""
    with contextlib.suppress(OSError), path.open("rb") as handle:
        _release_cache(handle.fileno())


def _release_cache(fd: int) -> None:
    """Ask the kernel to write a file's cached pages back and drop those already written.

    A campaign writes gigabytes once (its recording, and every run's, which
    it reads once to merge); kept in the page cache they push out other
    files' pages, and on a virtual machine each new page the cache takes
    costs far more than reusing a freed one (measured here: the second half
    of a 1000-run campaign spent a quarter of its time copying into new
    cache pages). Does not wait: pages still being written stay until a
    later call.
    """
    if hasattr(os, "posix_fadvise"):  # not on macOS
        with contextlib.suppress(OSError):
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)


class CampaignRecording:
    """The campaign's ``.rrd``: its blueprint, then every run's recording, streamed in run order
    while the runs go on.

    The blueprint file ``layout`` goes first, then the runs' files are piped,
    as they finish, through ``rerun rrd filter`` (which re-frames the
    recordings without recompacting them, so it keeps up with the runs and
    little is left to do when the last one ends). Runs are added in the
    order of ``order`` whatever order they finish in. The filter's output is
    written by a thread that hashes it on the way, so the manifest need not
    read the file (gigabytes) again; the runs' files, once merged, and the
    campaign file, once hashed, are let go from the page cache
    (:func:`_release_cache`). ``finish`` checks the result and renames it
    into place, so the campaign file is complete or absent, never partial;
    leaving the ``with`` block without ``finish`` discards it.
    """

    def __init__(self, target: Path, order: list[int], layout: Path) -> None:
        self.target = target
        self.tmp = target.with_name(f".{target.name}.tmp")
        self.tmp.unlink(missing_ok=True)
        self._order = order
        self._next = 0
        self._finished: dict[int, Path | None] = {}
        self._sent: collections.deque[Path] = collections.deque()
        self._digest = hashlib.sha256()
        self._size = 0
        # a file, not a pipe: a full pipe would stall the filter; closed in __exit__
        self._stderr = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115
        command = [sys.executable, "-m", "rerun_cli", "rrd", "filter"]  # to standard output
        # its own process group: rerun_cli runs the rerun binary as a child, and an
        # abandoned filter must stop with it (see __exit__)
        self.process = subprocess.Popen(
            command,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            start_new_session=True,
            preexec_fn=die_with_parent,  # killed with qualify, however qualify ends
        )
        resize = getattr(fcntl, "F_SETPIPE_SZ", None)  # Linux only
        for pipe in (self.process.stdin, self.process.stdout):
            if resize is not None:
                with contextlib.suppress(OSError):  # larger pipes: fewer wake-ups on both sides
                    fcntl.fcntl(pipe.fileno(), resize, PIPE_BYTES)
        self._write_error: OSError | None = None
        self._writer = threading.Thread(target=self._write_output, daemon=True)
        self._writer.start()
        with contextlib.suppress(BrokenPipeError):  # the filter stopped; finish() reports why
            _send_file(layout, self.process.stdin.fileno())

    def _write_output(self) -> None:
        """Copy the filter's output to the file through one reused buffer, hashing it."""
        buffer = memoryview(bytearray(PIPE_BYTES))
        source = self.process.stdout.fileno()
        try:
            with self.tmp.open("wb", buffering=0) as out:
                while count := os.readv(source, [buffer]):
                    block = buffer[:count]
                    self._digest.update(block)
                    while block:
                        block = block[out.write(block) :]
                    if (self._size + count) // RELEASE_BYTES > self._size // RELEASE_BYTES:
                        _release_cache(out.fileno())  # hashed already: not read again
                    self._size += count
        except OSError as exc:  # a full disk: drain the filter (it must not block), say why
            self._write_error = exc
            while os.readv(source, [buffer]):
                pass

    def __enter__(self) -> CampaignRecording:
        return self

    def __exit__(self, *_: object) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        with contextlib.suppress(OSError):
            self.process.stdin.close()
        self._writer.join()
        self.tmp.unlink(missing_ok=True)
        self._stderr.close()

    def add(self, index: int, path: Path | None) -> None:
        """Run ``index`` is done; ``path`` is its recording (None or absent: it has none)."""
        self._finished[index] = path
        while self._next < len(self._order) and self._order[self._next] in self._finished:
            part = self._finished.pop(self._order[self._next])
            self._next += 1
            if part is not None and part.is_file():
                try:
                    _send_file(part, self.process.stdin.fileno())
                except BrokenPipeError:
                    return  # the filter stopped; finish() reports why
                # merged: its writeback starts now, and DROP_BEHIND runs later, written
                # back by then, its pages go
                _release_file_cache(part)
                self._sent.append(part)
                if len(self._sent) > DROP_BEHIND:
                    _release_file_cache(self._sent.popleft())

    def finish(self) -> dict[str, Any]:
        """Wait for the last recordings to pass; the file's size and SHA-256 (raise if the
        filter failed)."""
        with contextlib.suppress(BrokenPipeError):
            self.process.stdin.close()
        self.process.wait()
        self._writer.join()
        if self._write_error is not None:
            raise OSError(self._write_error.errno, self._write_error.strerror, str(self.target))
        if self.process.returncode != 0 or self._size == 0:
            self._stderr.seek(0)
            raise RuntimeError(f"rerun rrd filter failed: {self._stderr.read().strip()[-500:]}")
        os.replace(self.tmp, self.target)
        return {"size": self._size, "sha256": self._digest.hexdigest()}
