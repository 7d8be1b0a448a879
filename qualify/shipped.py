"""The files qualify ships: campaigns, rigs, profiles, rig logs, tables, templates, JSON Schema.

They live in the repository's top-level folders (``campaigns/``, ``rigs/`` ...);
``qualify/_data/<folder>`` is a symbolic link to each, and the wheel carries the
files there, side by side, so the campaigns' relative paths (``../rigs/...``)
hold in a checkout, an editable install and an installed wheel alike.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

DATA = Path(str(files("qualify") / "_data"))
CAMPAIGNS = DATA / "campaigns"
TEMPLATES = DATA / "templates"
SCHEMA_FILE = DATA / "schema" / "campaign.schema.json"


@dataclass(frozen=True)
class ShippedCampaign:
    """A shipped campaign: its name (``campaign.name``), file and one-line description."""

    name: str
    path: Path
    description: str


def shipped_campaigns() -> list[ShippedCampaign]:
    """Every ``*.yaml`` in the shipped campaigns folder, by file name."""
    from ruamel.yaml import YAML

    found = []
    for path in sorted(CAMPAIGNS.glob("*.yaml")):
        document = YAML(typ="safe").load(path.read_text()) or {}
        header = document.get("campaign") or {}
        description = " ".join(str(header.get("description", "")).split())
        found.append(ShippedCampaign(str(header.get("name", path.stem)), path, description))
    return found


def find_shipped(name: str) -> Path | None:
    """The shipped campaign called ``name`` (its campaign name or its file's stem), if any."""
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        return None
    for campaign in shipped_campaigns():
        if name in (campaign.name, campaign.path.stem):
            return campaign.path
    return None
