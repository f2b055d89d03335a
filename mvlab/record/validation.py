"""Event payloads checked against their JSON Schemas (``schemas.EVENT_SCHEMAS``).

fastjsonschema compiles each schema to Python once (about 5 us an event, so every outgoing
event is checked); a payload it rejects is explained by ``jsonschema``'s ``best_match``, which
names the most specific problem and its JSON path, inside ``anyOf`` branches too.
"""

from collections.abc import Callable
from functools import cache
from typing import Any

import fastjsonschema
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from mvlab.record.errors import InvalidEventError
from mvlab.record.schemas import EVENT_SCHEMAS


@cache
def _check(name: str) -> Callable[[Any], Any]:
    return fastjsonschema.compile(EVENT_SCHEMAS[name])


def validate(value: Any, name: str) -> None:
    """Raise InvalidEventError naming event schema ``name``, the JSON path ($.field) and the
    problem if ``value`` breaks that schema."""
    try:
        _check(name)(value)
    except fastjsonschema.JsonSchemaValueException as fast:
        error = best_match(Draft202012Validator(EVENT_SCHEMAS[name]).iter_errors(value))
        where, problem = (error.json_path, error.message) if error else (fast.name, fast.message)
        raise InvalidEventError(f"{name}: {where}: {problem}") from None
