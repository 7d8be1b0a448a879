"""What is wrong with an input, said one way: the messages of campaign, rig and profile loading.

Every problem is one line, ``where: dotted.path: what is wrong (got ...)``, ``where`` the
source (with ``file:line`` for a YAML document). A name that does not exist (an unknown key,
a dotted parameter path of ``rig.set``, a matrix axis or a dispersion) comes with the one
close name, ``(did you mean 'x'?)``, from :func:`did_you_mean`.

Parameters are named by dotted paths into their nested mapping (``shaft.stiffness_Nm_per_rad``
in a rig, ``lambda_1_per_s`` in a controller): :func:`get_parameter` reads one and
:func:`set_parameter` sets one, with the same rules and messages for the rig, the controller,
the load, the profile and the torque reference.
"""

from __future__ import annotations

import difflib
import re
import types
import typing
from typing import Any

from pydantic import BaseModel, ValidationError
from ruamel.yaml.comments import CommentedMap, CommentedSeq

from qualify.errors import ParameterError
from qualify.io.tables import cell_text

# the key that names the kind of a group of parameters (the rig's friction.model, the type
# of a controller, a load or a profile): pydantic's union tag, left out of the paths shown
KIND_KEYS = ("model", "type")


def did_you_mean(name: str, candidates: typing.Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the candidate closest to ``name``, or '' when none is close."""
    others = [c for c in candidates if c != name]
    close = difflib.get_close_matches(name, others, n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


# --- parameters by dotted path --------------------------------------------------------


def _parent(tree: dict[str, Any], path: str) -> tuple[dict[str, Any], str]:
    """The mapping that holds the parameter at ``path``, and the parameter's key in it."""
    node = tree
    *groups, leaf = path.split(".")
    for key in groups:
        if not isinstance(node.get(key), dict):
            names = [k for k, v in node.items() if isinstance(v, dict)]
            raise ParameterError(f"no parameter group {key!r}{did_you_mean(key, names)}")
        node = node[key]
    if leaf not in node:
        raise ParameterError(f"no parameter {leaf!r}{did_you_mean(leaf, list(node))}")
    return node, leaf


def get_parameter(tree: dict[str, Any], path: str) -> Any:
    """The value at a dotted ``path`` in a nested mapping of parameters; raises
    :class:`ParameterError` naming the first part that does not exist."""
    node, leaf = _parent(tree, path)
    return node[leaf]


def set_parameter(tree: dict[str, Any], path: str, value: Any) -> None:
    """Set the parameter at a dotted ``path`` in a nested mapping of parameters, in place.

    A mapping given for a group of parameters changes the keys it names, the others keep
    their values; unless it names another kind (``model`` or ``type``): then its own
    parameters only, those not given taking that kind's defaults. Changing a group's kind
    alone starts it from the new kind's defaults too. Raises :class:`ParameterError` naming
    the first part of the path that does not exist, with the closest name.
    """
    node, leaf = _parent(tree, path)
    if isinstance(node[leaf], dict):
        if not isinstance(value, dict):
            raise ParameterError(
                f"{leaf!r} is a group of parameters; give a mapping or a path inside it"
            )
        group = node[leaf]
        if all(value.get(k, group.get(k)) == group.get(k) for k in KIND_KEYS):
            value = {**group, **value}  # keys not given keep their values
    elif leaf in KIND_KEYS and value != node[leaf]:
        node.clear()  # a new kind starts from its own defaults
    node[leaf] = value


# --- where a problem is in a YAML document ------------------------------------------


def split_path(dotted: str) -> list[Any]:
    """``a.b[2].c`` as ``['a', 'b', 2, 'c']``."""
    parts: list[Any] = []
    for token in re.findall(r"[^.\[\]]+|\[\d+\]", dotted):
        parts.append(int(token[1:-1]) if token.startswith("[") else token)
    return parts


def line_of(document: Any, loc: list[Any]) -> int:
    """1-based line of the deepest node along loc that exists in a YAML document.

    Keys the file writes with dots (matrix axes, dispersions, rig.set) are
    matched by joining the following path elements; union tags are skipped.
    """
    node, line = document, 1
    if isinstance(node, CommentedMap | CommentedSeq):
        line = node.lc.line + 1
    i = 0
    while i < len(loc):
        key = loc[i]
        if isinstance(node, CommentedSeq) and isinstance(key, int) and key < len(node):
            line, node, i = node.lc.item(key)[0] + 1, node[key], i + 1
            continue
        if not isinstance(node, CommentedMap):
            break
        for j in range(len(loc), i, -1):
            joined = ".".join(str(k) for k in loc[i:j])
            if joined in node:
                line, node, i = node.lc.key(joined)[0] + 1, node[joined], j
                break
        else:
            i += 1  # not in the file (a union tag or a missing key): keep looking deeper
    return line


# --- pydantic's errors as lines ---------------------------------------------------------


def _has(node: Any, key: Any) -> bool:
    """Whether the data has this mapping key or sequence index."""
    if isinstance(node, dict):
        return key in node
    return isinstance(node, list) and isinstance(key, int) and key < len(node)


def _is_tag(key: Any, node: dict[str, Any]) -> bool:
    """Whether a key of pydantic's error location is a union tag, not a key of the data."""
    if isinstance(key, str) and key.startswith("function-"):
        return True
    return any(node.get(k) == key for k in KIND_KEYS)


def format_loc(loc: tuple[Any, ...], data: Any) -> str:
    """Dotted path of an error location, leaving out the union tags pydantic inserts."""
    parts: list[str] = []
    node = data
    for key in loc:
        if _has(node, key):
            node = node[key]
        elif isinstance(node, dict) and _is_tag(key, node):
            continue
        parts.append(f"[{key}]" if isinstance(key, int) else str(key))
    return ".".join(parts).replace(".[", "[")


def _strip(annotation: Any) -> Any:
    """The type inside ``Annotated[...]`` and ``X | None``."""
    while True:
        if typing.get_origin(annotation) is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
            continue
        if typing.get_origin(annotation) in (typing.Union, types.UnionType):
            members = [a for a in typing.get_args(annotation) if a is not type(None)]
            if len(members) == 1:
                annotation = members[0]
                continue
        return annotation


def _models_of(annotation: Any, node: Any) -> list[type[BaseModel]]:
    """The models a type names for this data: itself, or of a union the member whose kind
    (``model``, ``type``) the data names, else every member."""
    annotation = _strip(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return []
    models = [m for a in typing.get_args(annotation) for m in _models_of(a, None)]
    if isinstance(node, dict):
        named = [
            m
            for m in models
            if any(k in node and k in m.model_fields for k in KIND_KEYS)
            and all(m.model_fields[k].default == node[k] for k in KIND_KEYS if k in m.model_fields)
        ]
        if named:
            return named
    return models


def _keys(models: list[type[BaseModel]]) -> dict[str, Any]:
    """The keys the models take (field aliases where given), with their fields."""
    return {f.alias or n: f for m in models for n, f in m.model_fields.items()}


def _place(model: Any, loc: tuple[Any, ...], data: Any) -> tuple[Any, Any] | None:
    """The type and the data where loc points in data validated as ``model`` (None: not a
    place the types describe)."""
    annotation, node = model, data
    for key in loc:
        models = _models_of(annotation, node)
        if models:
            keys = _keys(models)
            if key not in keys:
                if isinstance(node, dict) and _is_tag(key, node):
                    continue  # pydantic's union tag, not a key of the data
                return None
            annotation = keys[key].annotation
        elif typing.get_origin(_strip(annotation)) in (dict, list):
            annotation = typing.get_args(_strip(annotation))[-1]
        else:
            return None
        node = node.get(key) if isinstance(node, dict) else None
    return annotation, node


def _unknown_key(key: str, model: Any, loc: tuple[Any, ...], data: Any) -> str:
    """What to say of a key the model does not take at loc: the closest name, or, where it
    is a parameter of another kind (another friction model), which kind the data chose."""
    place = _place(model, loc, data)
    if place is None:
        return f"unknown key {key!r}"
    annotation, node = place
    chosen = _keys(_models_of(annotation, node))
    if key not in chosen and key in _keys(_models_of(annotation, None)):
        kind = next(f"{k} {node[k]!r}" for k in KIND_KEYS if k in node)
        return f"unknown key {key!r} (not a parameter of {kind})"
    return f"unknown key {key!r}{did_you_mean(key, chosen)}"


def problem(err: Any) -> str:
    """pydantic's message of one error, without its ``Value error, `` prefix."""
    return err["msg"].removeprefix("Value error, ")


def given(message: str, value: Any) -> str:
    """``message (got value)``, unless the message says what was given already or the value
    is a whole mapping or list."""
    if isinstance(value, dict | list) or "got " in message:
        return message
    return f"{message} (got {cell_text(value)})"


def describe(err: Any, model: Any, data: Any) -> str:
    """What one of pydantic's errors says is wrong, in the house's words (no path)."""
    kind, loc = err["type"], tuple(err["loc"])
    if kind == "extra_forbidden":
        return _unknown_key(str(loc[-1]), model, loc[:-1], data)
    if kind == "missing":
        return "required key missing"
    if kind == "union_tag_not_found":  # the key that names the kind
        key = str(err.get("ctx", {}).get("discriminator", "type")).strip("'")
        return f"required key missing: {key}"
    if kind == "union_tag_invalid":
        expected = err.get("ctx", {}).get("expected_tags", "")
        return f"unknown type {err['input'].get('type')!r}, expected one of {expected}"
    return given(problem(err), err["input"]) if "input" in err else problem(err)


def error_lines(
    exc: ValidationError, model: Any, data: Any, source: str, *, lines: bool = False
) -> list[str]:
    """One line per problem of ``exc``, raised validating ``data`` as ``model`` (a model or a
    type): ``source: dotted.path: what is wrong``; ``lines``: ``source:line: ...``, data
    being the YAML document read from source."""
    found = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        text = describe(err, model, data)
        where = format_loc(loc, data)
        if not where:  # a model-level check: its message starts with the path it concerns
            match = re.match(r"^([A-Za-z_][\w.\[\]-]*): ", text)
            if match:
                where, text = match.group(1), text[match.end() :]
                loc = tuple(split_path(where))
        prefix = f"{source}:{line_of(data, list(loc))}: " if lines else f"{source}: "
        found.append(prefix + (f"{where}: {text}" if where else text))
    return list(dict.fromkeys(found))
