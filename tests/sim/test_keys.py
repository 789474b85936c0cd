"""The settings' key text: from the fields alone, and every key written before a setting was
added still the same."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import pytest

from inon.sim.domains import parse_domains
from inon.sim.errors import SimError
from inon.sim.keys import check_key_fields, key_text, later_field
from inon.sim.runner import SimConfig
from inon.sim.settings import DropSettings

# The default drop settings' key, as the physics prior's cache and the default simulated set's
# folder name have been keyed since these settings existed: pinned, so that no change to the
# fields or to the key layout can rename a user's caches in silence.
DEFAULT_KEY = (
    "DropSettings(drop_gap_m=0.01, lateral_sigma_m=0.004, lateral_max_m=0.015, "
    "target_jitter_m=0.004, target_yaw_jitter_deg=10.0, hold_tilt_sigma_deg=2.0, "
    "hold_yaw_range_deg=30.0, time_step_s=0.0010416666666666667, max_time_s=4.0, "
    "rest_linear_mps=0.008, rest_angular_rps=0.08, rest_time_s=0.15, "
    "contact_tolerance_m=0.002, release_speed_sigma_mps=0.015, release_spin_sigma_rps=0.3, "
    "fit_margin=0.92, max_container_tilt_deg=35.0, friction_scale=0.6)"
    "+leaning_counts_in=True+heavy_end_first=True"
)


def test_the_default_settings_key_is_the_one_caches_were_named_by() -> None:
    assert DropSettings().key_text() == DEFAULT_KEY


def test_later_settings_key_in_the_order_they_were_added_only_when_set() -> None:
    base = dataclasses.replace(DropSettings(), leaning_counts_in=False, heavy_end_first=False)
    assert base.key_text() == repr(base)  # every later setting at its no-op value
    changed = dataclasses.replace(
        base, fixed_targets="containers", end_first=True, restitution_scale=0.5
    )
    # the order of LATER_KEYS (when each joined the key), not of the fields' declarations
    assert changed.key_text() == (
        repr(base) + "+end_first=True+restitution_scale=0.5+fixed_targets='containers'"
    )


def test_a_sim_config_keys_by_its_repr_with_the_drop_settings_later_ones_at_the_end() -> None:
    config = SimConfig(trials=3, seed=0)
    assert config.key_text() == repr(config) + "+leaning_counts_in=True+heavy_end_first=True"


def test_a_world_other_than_the_default_is_in_the_key() -> None:
    default = SimConfig(trials=3)
    other = dataclasses.replace(default, world=parse_domains(["clutter=1-3"]))
    assert other.key_text() != default.key_text()
    assert other.key_text().startswith(repr(default))  # the head is the same
    assert "+world=" in other.key_text()


@dataclasses.dataclass(frozen=True)
class _Keyed:
    first: float = 1.0
    added: bool = later_field(True, no_op=False)

    LATER_KEYS: ClassVar[tuple[str, ...]] = ("added",)


def test_key_text_of_any_settings_dataclass() -> None:
    assert key_text(_Keyed()) == "_Keyed(first=1.0)+added=True"
    assert key_text(_Keyed(added=False)) == "_Keyed(first=1.0)"
    check_key_fields(_Keyed)


def test_a_field_that_keys_neither_way_is_refused() -> None:
    @dataclasses.dataclass(frozen=True)
    class Hidden:
        first: float = 1.0
        hidden: float = dataclasses.field(default=0.0, repr=False)  # in no key at all

    with pytest.raises(SimError, match="Hidden.hidden"):
        check_key_fields(Hidden)

    @dataclasses.dataclass(frozen=True)
    class Unlisted:
        first: float = 1.0
        added: float = later_field(0.0)  # declared later, but not in LATER_KEYS

    with pytest.raises(SimError, match="Unlisted.added"):
        check_key_fields(Unlisted)

    class Misnamed(_Keyed):
        LATER_KEYS = ("added", "gone")

    with pytest.raises(SimError, match="names no field"):
        check_key_fields(dataclasses.dataclass(frozen=True)(Misnamed))
