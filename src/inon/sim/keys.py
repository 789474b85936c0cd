"""The key text of the simulator's settings: what names a cache (the physics prior, the default
simulated set's folder) after everything that shapes a drop.

A settings dataclass keys in two parts, from its fields alone:

- the head, `Name(field=value, ...)`: every field of the first key layout, as the dataclass's
  repr writes it (a nested settings dataclass by its own head);
- the tail: each field added since, named in the class's `LATER_KEYS` in the order they were
  added, as `+field=value`, only when the field is not at its no-op value (declared with
  `later_field`). A nested dataclass's tail comes before its owner's.

So a setting added later changes no key written before it: at its no-op value it is not in
the key, and every earlier key reads as it did. Such a field stays out of the repr too (the
head is the repr), and `check_key_fields` refuses a class whose fields are not all declared
one way or the other.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from inon.sim.errors import SimError

NO_OP = "key_no_op"  # the field metadata holding a later field's no-op value


def later_field(
    default: Any = dataclasses.MISSING,
    *,
    no_op: Any = dataclasses.MISSING,
    default_factory: Callable[[], Any] | None = None,
) -> Any:
    """A field added to a settings dataclass after its first key layout: out of the repr, and
    in `key_text` only when not at `no_op` (its default, unless given: a setting whose default
    was later turned on keys by its no-op value, off)."""
    if default_factory is not None:
        value = default_factory() if no_op is dataclasses.MISSING else no_op
        return dataclasses.field(
            default_factory=default_factory, repr=False, metadata={NO_OP: value}
        )
    value = default if no_op is dataclasses.MISSING else no_op
    return dataclasses.field(default=default, repr=False, metadata={NO_OP: value})


def check_key_fields(cls: type) -> None:
    """Every field of `cls` keys one way: in the head (in the repr, not later) or later (a
    `later_field` named in LATER_KEYS); a SimError naming the field otherwise."""
    later = getattr(cls, "LATER_KEYS", ())
    for item in dataclasses.fields(cls):
        is_later = NO_OP in item.metadata
        if is_later != (item.name in later) or is_later == item.repr:
            raise SimError(
                f"{cls.__name__}.{item.name}: a field keys in the repr, or as a later_field "
                "named in LATER_KEYS, not both and not neither"
            )
    unknown = set(later) - {item.name for item in dataclasses.fields(cls)}
    if unknown:
        raise SimError(f"{cls.__name__}.LATER_KEYS names no field {sorted(unknown)}")


def _parts(settings: object) -> tuple[str, str]:
    later = getattr(type(settings), "LATER_KEYS", ())
    fields = {item.name: item for item in dataclasses.fields(settings)}  # type: ignore[arg-type]
    shown: list[str] = []
    tail = ""
    for item in fields.values():
        if item.name in later:
            continue
        value = getattr(settings, item.name)
        if dataclasses.is_dataclass(value) and hasattr(type(value), "LATER_KEYS"):
            head, nested_tail = _parts(value)
            shown.append(f"{item.name}={head}")
            tail += nested_tail
        else:
            shown.append(f"{item.name}={value!r}")
    for name in later:
        value = getattr(settings, name)
        if value != fields[name].metadata[NO_OP]:
            tail += f"+{name}={value!r}"
    return f"{type(settings).__qualname__}({', '.join(shown)})", tail


def key_text(settings: object) -> str:
    """The key text of a settings dataclass (see the module doc)."""
    head, tail = _parts(settings)
    return head + tail
