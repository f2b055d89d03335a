"""Event payloads checked against their JSON Schemas (``schemas.EVENT_SCHEMAS``) with
fastjsonschema: each schema is compiled to Python once, cheap enough for every outgoing event."""

from collections.abc import Callable
from functools import cache
from typing import Any

import fastjsonschema

from mvlab.record.errors import InvalidEventError
from mvlab.record.schemas import EVENT_SCHEMAS


@cache
def _validator(name: str) -> Callable[[Any], Any]:
    return fastjsonschema.compile(EVENT_SCHEMAS[name])


def validate(value: Any, name: str) -> None:
    """Raise InvalidEventError naming event schema ``name`` and the JSON path ($.field) if
    ``value`` breaks that schema."""
    try:
        _validator(name)(value)
    except fastjsonschema.JsonSchemaValueException as e:
        where = "$" + e.message[len("data"):] if e.message.startswith("data") else e.message
        raise InvalidEventError(f"{name}: {where}") from None
