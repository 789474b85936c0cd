"""A typed results record as the JSON it is written as, read off its dataclass fields, so that a
record's fields are declared once (the dataclass) and its JSON keys follow them in order."""

from __future__ import annotations

import dataclasses
from typing import Any


def record_json(record: Any) -> dict[str, Any]:
    """A dataclass record's fields, in declaration order, each as `json_value` turns it."""
    return {f.name: json_value(getattr(record, f.name)) for f in dataclasses.fields(record)}


def json_value(value: Any) -> Any:
    """A field's value as JSON: a value with its own `to_json` as that gives it, a dataclass
    as its fields (`record_json`), a tuple or list as a list, a dict key for key; anything
    else (text, numbers, None) as it is."""
    if hasattr(value, "to_json"):
        return value.to_json()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return record_json(value)
    if isinstance(value, tuple | list):
        return [json_value(v) for v in value]
    if isinstance(value, dict):
        return {k: json_value(v) for k, v in value.items()}
    return value
