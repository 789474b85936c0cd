"""Resolve object names as operators typed them ("65-h_cup", "philips", "_ca") to catalog names.

Resolution, in order (the first that gives an answer wins):
1. the name itself, or the same name up to case and separators ("065_h_cups" = "065-h_cups");
2. `NAME_ALIASES`, whole names seen misspelled in the paper's files whose fix is not a matter of
   distance ("007_rubiks" -> "077_rubiks_cube": the number is a typo of another object's);
3. `WORD_ALIASES` rewrite word sequences ("foam_block" -> "foam_brick"), then a fuzzy match:
   a name is split into number, variant letter and words ("065-h_cups" -> 65, "h", ["cups"])
   and each catalog name gets a cost: numbers compare as integers (leading zeros do not matter;
   one wrong digit costs 1), variant letters must agree, each typed word must equal the catalog
   word at its place, be a prefix of it (truncation, "ca" for "can") or be within a small edit
   distance (Damerau-Levenshtein, "philips" for "phillips"); catalog words left untyped at the
   end cost 0.5 each ("rubiks" for "rubiks_cube"). The cheapest catalog name wins; a tie, or no
   name within the limits, is an error listing the candidates.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

from inon.errors import MAX_NAME_CHARS
from inon.objects.errors import NameResolutionError

# Typed (canonical form, see `canonical`) -> catalog name. Misspellings found in the operators'
# trial files that the fuzzy matcher cannot or should not decide alone.
NAME_ALIASES: dict[str, str] = {
    "007_rubiks": "077_rubiks_cube",
    "007_rubiks_cube": "077_rubiks_cube",
    "foam_block": "061_foam_brick",
    "061_foam_block": "061_foam_brick",
    "61_foam_block": "061_foam_brick",
}

# Typed word sequence -> catalog word sequence, applied before fuzzy matching.
WORD_ALIASES: dict[tuple[str, ...], tuple[str, ...]] = {
    ("foam", "block"): ("foam", "brick"),
    ("philips",): ("phillips",),
    ("philip",): ("phillips",),
    ("rubix",): ("rubiks",),
    ("rubik",): ("rubiks",),
    ("legos",): ("lego",),
}

MISSING_WORD_COST = 0.5
WRONG_DIGIT_COST = 1.0
MAX_TOTAL_COST = 3.0

_SEPARATORS = re.compile(r"[\s\-_]+")
_PARTS = re.compile(r"^(?P<number>\d+)?(?:_?(?P<variant>[a-z])(?=_|$))?_?(?P<words>.*)$")


def canonical(name: str) -> str:
    """Lower case with runs of spaces, '-' and '_' made one '_'."""
    return _SEPARATORS.sub("_", name.strip().lower()).strip("_")


@dataclass(frozen=True)
class NameParts:
    number: int | None
    number_text: str | None
    variant: str | None
    words: tuple[str, ...]


def split_name(name: str) -> NameParts:
    """'065-h_cups' -> (65, 'h', ('cups',)); '027-skillet' -> (27, None, ('skillet',))."""
    match = _PARTS.match(canonical(name))
    assert match is not None  # every group is optional: the pattern matches any string
    number_text = match["number"]
    words = tuple(word for word in match["words"].split("_") if word)
    return NameParts(
        None if number_text is None else int(number_text), number_text, match["variant"], words
    )


def edit_distance(a: str, b: str) -> int:
    """Damerau-Levenshtein distance (optimal string alignment: one transposition counts 1)."""
    previous_previous: list[int] = []
    previous = list(range(len(b) + 1))
    for i, char_a in enumerate(a, start=1):
        current = [i] + [0] * len(b)
        for j, char_b in enumerate(b, start=1):
            current[j] = min(
                previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (char_a != char_b)
            )
            if i > 1 and j > 1 and char_a == b[j - 2] and a[i - 2] == char_b:
                current[j] = min(current[j], previous_previous[j - 2] + 1)
        previous_previous, previous = previous, current
    return previous[-1]


def _word_cost(typed: str, catalog: str) -> float:
    if typed == catalog:
        return 0.0
    if len(typed) >= 2 and catalog.startswith(typed):
        return 0.25  # truncated while typing
    distance = edit_distance(typed, catalog)
    # About one slip per four letters; very short words must match exactly (or as a prefix).
    allowed = max(len(typed), len(catalog)) // 4
    return float(distance) if distance <= allowed else math.inf


def _number_cost(typed: NameParts, catalog: NameParts) -> float:
    if typed.number is None:
        return 0.0
    if catalog.number is None:
        return math.inf
    if typed.number == catalog.number:
        return 0.0
    width = max(3, len(typed.number_text or ""))
    typed_digits, catalog_digits = f"{typed.number:0{width}d}", f"{catalog.number:0{width}d}"
    wrong = sum(a != b for a, b in zip(typed_digits, catalog_digits, strict=True))
    # A single mistyped digit is plausible only when the words confirm the object.
    return WRONG_DIGIT_COST if wrong == 1 and typed.words else math.inf


def _words_cost(typed: tuple[str, ...], catalog: tuple[str, ...]) -> float:
    if len(typed) > len(catalog):
        return math.inf
    cost = sum(_word_cost(t, c) for t, c in zip(typed, catalog, strict=False))
    return cost + MISSING_WORD_COST * (len(catalog) - len(typed)) if typed else cost


def match_cost(typed: NameParts, catalog: NameParts) -> float:
    """How far a typed name is from a catalog name (inf: it cannot be that name)."""
    if typed.variant is not None and typed.variant != catalog.variant:
        return math.inf
    if typed.number is None and not typed.words:
        return math.inf
    return _number_cost(typed, catalog) + _words_cost(typed.words, catalog.words)


def _apply_word_aliases(words: tuple[str, ...]) -> tuple[str, ...]:
    for typed_words, catalog_words in WORD_ALIASES.items():
        size = len(typed_words)
        for start in range(len(words) - size + 1):
            if words[start : start + size] == typed_words:
                words = words[:start] + catalog_words + words[start + size :]
                break
    return words


@lru_cache(maxsize=16)
def _catalog(names: tuple[str, ...]) -> tuple[dict[str, str], tuple[tuple[str, NameParts], ...]]:
    by_canonical = {canonical(name): name for name in names}
    return by_canonical, tuple((name, split_name(name)) for name in names)


def resolve_typed_name(typed: str, names: Sequence[str]) -> str:
    """The catalog name (one of `names`) that `typed` means; NameResolutionError if unclear."""
    names = tuple(names)
    if typed in names:
        return typed
    if len(typed) > MAX_NAME_CHARS:  # before any matching: its cost grows with the length
        raise NameResolutionError(typed, f"is longer than any object name ({MAX_NAME_CHARS})")
    by_canonical, parsed = _catalog(names)
    key = canonical(typed)
    if not key:
        raise NameResolutionError(typed, "is empty")
    if key in by_canonical:
        return by_canonical[key]
    alias = NAME_ALIASES.get(key)
    if alias is not None and alias in names:
        return alias
    parts = split_name(typed)
    parts = NameParts(
        parts.number, parts.number_text, parts.variant, _apply_word_aliases(parts.words)
    )
    costs = sorted((match_cost(parts, catalog_parts), name) for name, catalog_parts in parsed)
    best = costs[0][0] if costs else math.inf
    if best > MAX_TOTAL_COST:
        closest = difflib.get_close_matches(key, list(by_canonical), n=5, cutoff=0.4)
        raise NameResolutionError(typed, "matches no object", [by_canonical[c] for c in closest])
    tied = [name for cost, name in costs if cost == best]
    if len(tied) > 1:
        raise NameResolutionError(typed, "is ambiguous", tied)
    return tied[0]
