"""Errors a user can cause, and how the command line reports them.

Every error a user can fix (bad input, a parameter out of range, a run that
diverged) derives from :class:`QualifyError`; the command line prints its
message without a traceback and exits with status 2.
"""

from __future__ import annotations


class QualifyError(Exception):
    """An error caused by the input, reported without a traceback (exit status 2)."""

    exit_status = 2


class ParameterError(QualifyError):
    """A parameter is missing, of the wrong type or out of range."""


class SimulationDiverged(QualifyError):
    """A run went numerically unstable; the message says when and in which state."""

    def __init__(self, message: str, time_s: float, state: str) -> None:
        super().__init__(message)
        self.time_s = time_s
        self.state = state


class OutputError(QualifyError):
    """A campaign's output folder is missing, damaged, or written by another format."""


class PluginError(QualifyError):
    """A plug-in (``qualify --plugin``) cannot be found, fails to import or registers badly."""
