"""Names of the recording files in a campaign's output folder (importing no Rerun)."""

from __future__ import annotations

from pathlib import Path

RECORDING_FILE = "recording.rrd"  # each run's own recording, in runs/<run-id>/


def layout_file(folder: Path, campaign: str) -> Path:
    """The campaign's blueprint file in its output folder: ``<campaign>.rbl``."""
    return folder / f"{campaign}.rbl"
