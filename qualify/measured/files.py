"""The log files a campaign's ``measured`` entry names (light: ``validate`` counts them)."""

from __future__ import annotations

import glob
from pathlib import Path

from qualify.campaign.loader import CampaignError, LoadedCampaign
from qualify.measured.spec import MeasuredSpec


def log_files(loaded: LoadedCampaign, name: str, spec: MeasuredSpec) -> list[Path]:
    """The files a ``measured`` entry names, sorted (a glob relative to the campaign file)."""
    field = f"measured.{name}.file"
    base = loaded.path.resolve().parent
    pattern = spec.file if Path(spec.file).is_absolute() else str(base / spec.file)
    files = sorted(
        Path(p).resolve() for p in glob.glob(pattern, recursive=True) if Path(p).is_file()
    )
    if not files:
        raise CampaignError(
            f"{loaded.locate(field)}: {field}: no file matches {spec.file!r} (under {base})"
        )
    for file in files:
        loaded.check_confined(file, field)
    return files
