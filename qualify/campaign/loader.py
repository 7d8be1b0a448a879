"""Read a campaign file: safe YAML, schema validation, errors that point at the line.

Every problem is reported as ``file:line: field.path: what is wrong (got ...)``,
with a "did you mean" suggestion for unknown keys. Relative paths in the
campaign (rig file, profile CSVs, hinge tables) are resolved against the
campaign file's folder.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap
from ruamel.yaml.error import MarkedYAMLError

from qualify.baselines import Baseline, open_baseline
from qualify.campaign.schema import Campaign
from qualify.errors import ParameterError, QualifyError
from qualify.io.files import sha256_of
from qualify.loads import HingeTable
from qualify.profiles import RecordedProfile
from qualify.rig import Rig
from qualify.rig.params import build_rig, override_problem
from qualify.validation import error_lines, line_of, split_path


class CampaignError(QualifyError):
    """A campaign file is malformed or names something that does not exist.

    ``CampaignError(lines=[...])``, one line per problem: whatever a line quotes from the file
    (a key, a path) is shown with its control and separator characters escaped, newlines too,
    so a key holding a newline or a terminal escape cannot split the line or reach the
    terminal. A message given as one string keeps its own line breaks and escapes the rest.
    """

    def __init__(self, message: str = "", *, lines: list[str] | None = None) -> None:
        if lines is None:
            lines = message.split("\n")
        super().__init__("\n".join(printable(line) for line in lines))


def printable(text: str) -> str:
    """``text`` with every character that is not printable escaped (``\\n``, ``\\x1b``, ...)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


@dataclass(frozen=True)
class LoadedCampaign:
    """A validated campaign with its source and its resolved rig."""

    campaign: Campaign
    path: Path
    sha256: str
    rig: Rig
    document: Any  # the YAML tree, for locating later errors
    confined_to: Path | None = None  # with --confine: every file read lies under this folder
    baselines: dict[Path, Baseline] = field(default_factory=dict)  # the criteria's, by folder

    def check_confined(self, file: Path, field: str) -> None:
        """Refuse a file outside the campaign's folder tree when the campaign is confined."""
        check_inside(file, self.confined_to, self.path, self.document, field)

    def locate(self, dotted: str) -> str:
        """``file:line`` of a dotted path in the campaign (as close as it exists)."""
        return f"{self.path}:{line_of(self.document, split_path(dotted))}"


MAX_YAML_BYTES = 1 << 20
MAX_YAML_DEPTH = 32  # a campaign nests 6 levels (monte_carlo.dispersions.<path>.<field>)
MAX_YAML_VALUES = 100_000  # a 2000-point matrix axis is 2000 values
# '[' and '{' nested before the YAML reader sees them: it recurses a level at a time and took
# 9 s to give up on 2000 levels (a campaign nests at most MAX_YAML_DEPTH)
MAX_FLOW_DEPTH = 200
_FLOW_BRACKET = re.compile(r"[\[\]{}]")


def _too_deep_at(text: str) -> int | None:
    """The line on which '[' and '{' first nest beyond MAX_FLOW_DEPTH, or None.

    Brackets are counted wherever they are (a quoted or commented one too): a count
    that errs high only for text of hundreds of unmatched brackets, never a campaign.
    """
    depth = 0
    for match in _FLOW_BRACKET.finditer(text):
        depth += 1 if match.group() in "[{" else -1
        if depth > MAX_FLOW_DEPTH:
            return text.count("\n", 0, match.start()) + 1
    return None


def _read_yaml(path: Path) -> Any:
    if not path.is_file():
        raise CampaignError(f"{path}: campaign file not found")
    yaml = YAML(typ="rt")  # round-trip loader: safe (no Python objects), keeps line numbers
    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise CampaignError(f"{path}: {size} bytes; a campaign or rig file has at most 1 MB")
        text = path.read_text(encoding="utf-8")
        line = _too_deep_at(text)
        if line is not None:
            raise CampaignError(
                f"{path}:{line}: invalid YAML: nested more deeply than {MAX_FLOW_DEPTH} "
                f"levels (a campaign nests at most {MAX_YAML_DEPTH})"
            )
        document = yaml.load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 1
        problem = exc.problem or exc.context or "invalid YAML"
        raise CampaignError(f"{path}:{line}: invalid YAML: {problem}") from None
    except UnicodeDecodeError:
        raise CampaignError(f"{path}: not a UTF-8 text file") from None
    except RecursionError:
        raise CampaignError(
            f"{path}: invalid YAML: nested more deeply than Python can read"
        ) from None
    except ValueError as exc:  # the constructor's own limits, e.g. integer digits
        problem = str(exc).split(";")[0]
        raise CampaignError(f"{path}: invalid YAML: {problem}") from None
    _check_extent(path, document)
    return document


def _check_extent(path: Path, document: Any) -> None:
    """Refuse YAML that nests too deeply or whose aliases expand it beyond any campaign."""
    stack, values = [(document, 1)], 0
    while stack:
        node, depth = stack.pop()
        values += 1
        if values > MAX_YAML_VALUES:
            raise CampaignError(
                f"{path}: more than {MAX_YAML_VALUES} values once its aliases are expanded; "
                "expected a campaign (aliases that repeat aliases multiply)"
            )
        if depth > MAX_YAML_DEPTH:
            raise CampaignError(
                f"{path}: nested more than {MAX_YAML_DEPTH} levels deep; expected a campaign"
            )
        if isinstance(node, dict):
            stack.extend((value, depth + 1) for value in node.values())
        elif isinstance(node, list):
            stack.extend((item, depth + 1) for item in node)


def _resolve_paths(campaign: Campaign, base: Path) -> Campaign:
    """Make every file path in the campaign absolute (relative to its folder)."""

    def absolute(p: Path) -> Path:
        return p if p.is_absolute() else (base / p).resolve()

    profiles = {
        name: p.model_copy(update={"file": absolute(p.file)})
        if isinstance(p, RecordedProfile)
        else p
        for name, p in campaign.profiles.items()
    }
    loads = {}
    for name, load in campaign.loads.items():
        coefficients = getattr(load, "coefficients", None)
        if isinstance(coefficients, HingeTable):
            load = load.model_copy(
                update={
                    "coefficients": coefficients.model_copy(
                        update={"file": absolute(coefficients.file)}
                    )
                }
            )
        loads[name] = load
    rig = campaign.rig
    if rig.from_file is not None:
        rig = rig.model_copy(update={"from_file": absolute(rig.from_file)})
    criteria = [
        k.model_copy(
            update={
                "baseline": k.baseline.model_copy(update={"folder": absolute(k.baseline.folder)})
            }
        )
        if k.baseline
        else k
        for k in campaign.criteria
    ]
    return campaign.model_copy(
        update={"profiles": profiles, "loads": loads, "rig": rig, "criteria": criteria}
    )


def _rig_of(campaign: Campaign, path: Path, document: Any) -> Rig:
    rig = Rig()
    if campaign.rig.from_file is not None:
        rig_path = campaign.rig.from_file
        if not rig_path.is_file():
            raise CampaignError(
                f"{path}:{line_of(document, ['rig', 'from'])}: rig.from: "
                f"rig file not found: {rig_path}"
            )
        rig_document = _read_yaml(rig_path)
        if rig_document is not None and not isinstance(rig_document, dict):
            raise CampaignError(
                f"{rig_path}:1: expected a mapping of rig parameters (loading_motor, shaft, "
                f"friction, ...), got {'a list' if isinstance(rig_document, list) else 'text'}"
            )
        try:
            rig = build_rig(rig_document or {}, source=str(rig_path), lines=True)
        except ParameterError as exc:
            raise CampaignError(str(exc)) from None
    for dotted, value in campaign.rig.set.items():
        try:
            rig = rig.with_overrides({dotted: value})
        except ParameterError as exc:
            where = f"{path}:{line_of(document, ['rig', 'set', dotted])}"
            raise CampaignError(
                f"{where}: rig.set.{printable(dotted)}: {override_problem(exc)}"
            ) from None
    return rig


def check_inside(file: Path, root: Path | None, path: Path, document: Any, field: str) -> None:
    """With ``root`` (``--confine``), refuse ``file`` unless it resolves (symbolic links
    followed) inside ``root``; ``field`` is where the campaign names it."""
    if root is not None and not Path(file).resolve().is_relative_to(root):
        raise CampaignError(
            f"{path}:{line_of(document, split_path(field))}: {field}: {file} is outside "
            f"the campaign's folder {root} (--confine keeps every read inside it)"
        )


def load_campaign(path: Path, confine: bool = False) -> LoadedCampaign:
    """Read and validate a campaign file; raises :class:`CampaignError` with file:line messages.

    ``confine`` refuses any file (rig, profile, table, also those named in the matrix)
    outside the campaign file's folder tree."""
    path = Path(path)
    document = _read_yaml(path)
    if not isinstance(document, CommentedMap):
        raise CampaignError(f"{path}:1: expected a mapping of campaign keys at the top level")
    try:
        campaign = Campaign.model_validate(document)
    except ValidationError as exc:
        raise CampaignError(
            lines=error_lines(exc, Campaign, document, str(path), lines=True)
        ) from None
    campaign = _resolve_paths(campaign, path.resolve().parent)
    root = path.resolve().parent if confine else None
    if campaign.rig.from_file is not None:
        check_inside(campaign.rig.from_file, root, path, document, "rig.from")
    for name, profile in campaign.profiles.items():
        if isinstance(profile, RecordedProfile):
            check_inside(profile.file, root, path, document, f"profiles.{name}.file")
            try:
                profile.load()
            except QualifyError as exc:
                line = line_of(document, ["profiles", name, "file"])
                raise CampaignError(f"{path}:{line}: profiles.{name}.file: {exc}") from None
    for name, load in campaign.loads.items():
        coefficients = getattr(load, "coefficients", None)
        if isinstance(coefficients, HingeTable):
            field = f"loads.{name}.coefficients.file"
            check_inside(coefficients.file, root, path, document, field)
            try:
                coefficients.splines()
            except QualifyError as exc:
                line = line_of(document, ["loads", name, "coefficients", "file"])
                raise CampaignError(
                    f"{path}:{line}: loads.{name}.coefficients.file: {exc}"
                ) from None
    baselines: dict[Path, Baseline] = {}
    for i, criterion in enumerate(campaign.criteria):
        if criterion.baseline is not None and criterion.baseline.folder not in baselines:
            folder, field = criterion.baseline.folder, f"criteria[{i}].baseline.folder"
            check_inside(folder, root, path, document, field)
            try:
                baselines[folder] = open_baseline(folder)
            except QualifyError as exc:
                line = line_of(document, split_path(field))
                raise CampaignError(f"{path}:{line}: {field}: {exc}") from None
    rig = _rig_of(campaign, path, document)
    return LoadedCampaign(
        campaign=campaign,
        path=path,
        sha256=sha256_of(path),
        rig=rig,
        document=document,
        confined_to=root,
        baselines=baselines,
    )
