"""The campaign JSON Schema for editors and validators (``qualify schema``).

pydantic writes the schema of :class:`~qualify.campaign.schema.Campaign`, with
the descriptions of the models' fields (the same text as docs/campaigns.md)
and the rules the models declare in ``json_schema_extra``. Two things are
changed here, for JSON Schema validators rather than OpenAPI tools:

- ``$schema`` (draft 2020-12) and ``$id`` are added. The project has no web
  address, so the id is a name in the reserved ``.invalid`` domain
  (RFC 2606), one per version of qualify; editors find the file itself by the
  path in a campaign's ``# yaml-language-server: $schema=`` line.
- A union of kinds chosen by a key (profiles, loads and controllers by
  ``type``, hinge-moment coefficients by ``type``) is written by pydantic as
  ``oneOf`` with OpenAPI's ``discriminator``, which JSON Schema validators
  ignore: a mistake in a sine profile was reported against every kind. Each
  becomes a mapping that requires the key, lists its values (``enum``) and
  selects the kind's schema with ``if``/``then`` on it, so a validator
  reports the errors of the kind the file names, and only those. In each
  kind's own schema the key is required (``const``), as ``qualify validate``
  requires it in a file; in Python it keeps its default
  (``SineProfile(frequency_Hz=1)``).
"""

from __future__ import annotations

from typing import Any

from qualify import __version__

DIALECT = "https://json-schema.org/draft/2020-12/schema"
SCHEMA_ID = f"https://qualify.invalid/schema/{__version__}/campaign.schema.json"


def _require_key(defs: dict[str, Any], key: str, mapping: dict[str, str]) -> None:
    """In each kind's own schema, the key that selects it is required (no default)."""
    for ref in mapping.values():
        kind = defs[ref.removeprefix("#/$defs/")]
        kind["properties"][key].pop("default", None)
        required = kind.setdefault("required", [])
        if key not in required:
            required.insert(0, key)


def _select_by_key(node: dict[str, Any]) -> dict[str, Any]:
    """A pydantic ``oneOf`` + ``discriminator`` node as ``if``/``then`` on the key."""
    rest = {k: v for k, v in node.items() if k not in ("oneOf", "discriminator")}
    key, mapping = node["discriminator"]["propertyName"], node["discriminator"]["mapping"]
    order = [choice.get("$ref") for choice in node["oneOf"]]  # as the union declares them
    mapping = dict(sorted(mapping.items(), key=lambda item: order.index(item[1])))
    tags = ", ".join(f"`{tag}`" for tag in mapping)
    return {
        **rest,
        "type": "object",
        "required": [key],
        "properties": {
            key: {
                "description": f"The kind, one of {tags}; the other keys are that kind's.",
                "enum": list(mapping),
            }
        },
        "allOf": [
            {
                "if": {"properties": {key: {"const": tag}}, "required": [key]},
                "then": {"$ref": ref},
            }
            for tag, ref in mapping.items()
        ],
    }


def _rewrite(node: Any, defs: dict[str, Any]) -> Any:
    """The schema with every discriminated union selected by ``if``/``then`` (in place)."""
    if isinstance(node, list):
        node[:] = [_rewrite(item, defs) for item in node]
    elif isinstance(node, dict):
        for key, value in node.items():
            node[key] = _rewrite(value, defs)
        if "discriminator" in node and "oneOf" in node:
            _require_key(
                defs, node["discriminator"]["propertyName"], node["discriminator"]["mapping"]
            )
            return _select_by_key(node)
    return node


def kinds_of(prop: dict[str, Any]) -> list[str] | None:
    """The ``$ref`` of each kind a union written by :func:`campaign_json_schema` selects
    (None for any other schema)."""
    branches = prop.get("allOf")
    if not branches or not all("if" in b and "$ref" in b.get("then", {}) for b in branches):
        return None
    return [b["then"]["$ref"] for b in branches]


def campaign_json_schema() -> dict[str, Any]:
    """The campaign JSON Schema (draft 2020-12), as shipped in schema/campaign.schema.json."""
    from qualify.campaign.schema import Campaign

    schema = Campaign.model_json_schema(by_alias=True)
    schema = _rewrite(schema, schema.get("$defs", {}))
    return {"$schema": DIALECT, "$id": SCHEMA_ID, **schema}
