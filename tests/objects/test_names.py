from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inon.objects.errors import NameResolutionError
from inon.objects.names import NAME_ALIASES, canonical, edit_distance, resolve_typed_name


@pytest.mark.parametrize(
    ("typed", "expected"),
    [
        ("065-h_cups", "065-h_cups"),
        ("65-h_cup", "065-h_cups"),  # missing leading zero, truncated ending
        ("065_H_Cups", "065-h_cups"),
        ("002_master_chef_ca", "002_master_chef_can"),  # "_ca" for "_can"
        ("005_tomato_soup_ca", "005_tomato_soup_can"),
        ("philips", "043_phillips_screwdriver"),
        ("043_philips_screwdriver", "043_phillips_screwdriver"),
        ("007_rubiks", "077_rubiks_cube"),  # the number is 007_tuna_fish_can's
        ("foam_block", "061_foam_brick"),
        ("27_skillet", "027-skillet"),
        ("063-f_marble", "063-f_marbles"),
        ("73-k_lego", "073-k_lego_duplo"),
        ("24", "024_bowl"),
        ("025_mugg", "025_mug"),
        ("tuna", "007_tuna_fish_can"),
    ],
)
def test_typed_names_resolve(typed: str, expected: str, object_names: tuple[str, ...]) -> None:
    assert resolve_typed_name(typed, object_names) == expected


@pytest.mark.parametrize(
    ("typed", "reason", "candidate"),
    [
        ("065_cups", "ambiguous", "065-a_cups"),
        ("cups", "ambiguous", "065-j_cups"),
        ("65-z_cups", "matches no object", "065-j_cups"),
        ("clamp", "matches no object", "051_large_clamp"),
        ("xylophone", "matches no object", None),
        ("  ", "empty", None),
    ],
)
def test_unclear_names_are_errors_listing_candidates(
    typed: str, reason: str, candidate: str | None, object_names: tuple[str, ...]
) -> None:
    with pytest.raises(NameResolutionError, match=reason) as error:
        resolve_typed_name(typed, object_names)
    if candidate is not None:
        assert candidate in error.value.candidates
        assert candidate in str(error.value)


def test_every_alias_points_at_a_catalog_name(object_names: tuple[str, ...]) -> None:
    assert set(NAME_ALIASES.values()) <= set(object_names)


def test_edit_distance_counts_a_transposition_once() -> None:
    assert edit_distance("philips", "phillips") == 1
    assert edit_distance("rubkis", "rubiks") == 1
    assert edit_distance("", "abc") == 3 and edit_distance("abc", "abc") == 0


@settings(max_examples=200, deadline=None)
@given(data=st.data())
def test_catalog_names_survive_typing_slips(
    data: st.DataObject, object_names: tuple[str, ...]
) -> None:
    name = data.draw(st.sampled_from(object_names))
    typed = name.upper() if data.draw(st.booleans()) else name
    typed = typed.replace("-", "_") if data.draw(st.booleans()) else typed.replace("_", "-", 1)
    if data.draw(st.booleans()):
        typed = typed.lstrip("0")  # leading zeros dropped
    last_word = canonical(name).rsplit("_", 1)[-1]
    if len(last_word) >= 4 and data.draw(st.booleans()):
        typed = typed[:-1]  # the ending truncated by one letter
    assert resolve_typed_name(typed, object_names) == name
