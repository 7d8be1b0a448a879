"""``qualify init NAME``: a commented starting campaign and its rig file, from the shipped ones.

NAME.yaml is the shipped case study (the campaign meant to be copied) under the
new name, its rig taken from the rig file written beside it and its editor
schema line pointing at the installed JSON Schema. Existing files are never
overwritten.
"""

from __future__ import annotations

import re
from pathlib import Path

from ruamel.yaml import YAML

from qualify.errors import QualifyError
from qualify.shipped import CAMPAIGNS, DATA, SCHEMA_FILE

TEMPLATE = CAMPAIGNS / "case_study.yaml"
DEFAULT_RIG = DATA / "rigs" / "seed_rig.yaml"
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")  # the schema's campaign.name
MODELINE = re.compile(r"^# yaml-language-server: \$schema=.*$", re.MULTILINE)


def _replace_value(lines: list[str], position: tuple[int, int], old: str, new: str) -> None:
    line, column = position
    if lines[line][column : column + len(old)] != old:
        raise QualifyError(f"{TEMPLATE}:{line + 1}: expected {old!r} here; cannot start from it")
    lines[line] = lines[line][:column] + new + lines[line][column + len(old) :]


def starter_text(name: str) -> tuple[str, Path]:
    """The starting campaign's text and the shipped rig file it needs beside it."""
    text = TEMPLATE.read_text(encoding="utf-8")
    document = YAML(typ="rt").load(text)
    lines = text.splitlines(keepends=True)
    header = document["campaign"]
    _replace_value(lines, header.lc.value("name"), str(header["name"]), name)
    rig = document.get("rig")
    if rig is not None and "from" in rig:
        source = (TEMPLATE.parent / str(rig["from"])).resolve()
        _replace_value(lines, rig.lc.value("from"), str(rig["from"]), source.name)
    else:
        source = DEFAULT_RIG
        keys = list(document)
        after = keys.index("seed") + 1 if "seed" in keys else keys.index("campaign") + 1
        at = document.lc.key(keys[after])[0]
        while at > 0 and lines[at - 1].startswith("#"):  # keep a key's comment above it
            at -= 1
        lines.insert(
            at, f"rig:\n  from: {source.name}   # the rig's parameters, beside this file\n\n"
        )
    started = (
        f"# Started with `qualify init {name}` from the shipped case study: change what you\n"
        f"# need, then `qualify validate {name}.yaml` and `qualify run {name}.yaml`.\n"
    )
    text = "".join(lines)
    modeline = f"# yaml-language-server: $schema={SCHEMA_FILE}"
    if MODELINE.search(text):
        text = MODELINE.sub(lambda _: f"{modeline}\n{started.rstrip()}", text, count=1)
    else:
        text = f"{modeline}\n{started}{text}"
    return text, source


def write_starter(name: str, folder: Path) -> list[Path]:
    """Write ``NAME.yaml`` and its rig file into ``folder``; the paths written."""
    name = name.removesuffix(".yaml")
    if not NAME.fullmatch(name):
        raise QualifyError(
            f"{name!r}: expected a campaign name of letters, digits, '_', '.' or '-' "
            "(at most 64, starting with a letter or digit)"
        )
    campaign = folder / f"{name}.yaml"
    if campaign.exists():
        raise QualifyError(f"{campaign}: exists already; not overwriting it")
    text, source = starter_text(name)
    rig = folder / source.name
    if rig.exists() and rig.read_bytes() != source.read_bytes():
        raise QualifyError(
            f"{rig}: exists already and differs from the shipped rig; not overwriting it"
        )
    written = [campaign]
    if not rig.exists():
        rig.write_bytes(source.read_bytes())
        written.append(rig)
    campaign.write_text(text, encoding="utf-8")
    return written
