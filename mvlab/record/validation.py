"""A small JSON Schema checker for the subset the event schemas use.

Supported keywords: ``type`` (one name or a list), ``enum``, ``properties``, ``required``,
``additionalProperties`` (boolean), ``items``, ``minItems``, ``maxItems``. Cheap enough to run on
every outgoing event.
"""

from collections.abc import Callable
from typing import Any

from mvlab.record.errors import InvalidEventError

_TYPE_CHECKS: dict[str, Callable[[Any], bool]] = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list | tuple),
    "string": lambda v: isinstance(v, str),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
    "boolean": lambda v: isinstance(v, bool),
    "null": lambda v: v is None,
}


def validate(value: Any, schema: dict, name: str, path: str = "$") -> None:
    """Raise InvalidEventError (naming event ``name`` and the JSON path) if value breaks schema."""
    types = schema.get("type")
    if types is not None:
        names = [types] if isinstance(types, str) else types
        if not any(_TYPE_CHECKS[t](value) for t in names):
            raise InvalidEventError(
                f"{name}: {path} must be {' or '.join(names)}, got {type(value).__name__} "
                f"{value!r:.60}"
            )
    if "enum" in schema and value not in schema["enum"]:
        raise InvalidEventError(f"{name}: {path} must be one of {schema['enum']}, got {value!r}")
    if isinstance(value, dict):
        _validate_object(value, schema, name, path)
    elif isinstance(value, list | tuple):
        _validate_array(value, schema, name, path)


def _validate_object(value: dict, schema: dict, name: str, path: str) -> None:
    missing = [key for key in schema.get("required", ()) if key not in value]
    if missing:
        raise InvalidEventError(f"{name}: {path} lacks required field(s) {missing}")
    properties = schema.get("properties", {})
    if schema.get("additionalProperties", True) is False:
        unknown = sorted(set(value) - set(properties))
        if unknown:
            raise InvalidEventError(
                f"{name}: {path} has unknown field(s) {unknown}; allowed: {sorted(properties)}"
            )
    for key, item in value.items():
        if not isinstance(key, str):
            raise InvalidEventError(f"{name}: {path} has a non-string key {key!r}")
        if key in properties:
            validate(item, properties[key], name, f"{path}.{key}")


def _validate_array(value: list | tuple, schema: dict, name: str, path: str) -> None:
    low, high = schema.get("minItems", 0), schema.get("maxItems")
    if len(value) < low or (high is not None and len(value) > high):
        bounds = f"{low}" if low == high else f"{low}..{'' if high is None else high}"
        raise InvalidEventError(f"{name}: {path} must hold {bounds} items, got {len(value)}")
    if "items" in schema:
        for index, item in enumerate(value):
            validate(item, schema["items"], name, f"{path}[{index}]")
