"""Choosing the simulator's drop settings without the test fold.

Each candidate setting (placement error, release push, release height, ...) is scored by the
agreement of its physics-only outcomes with the real robot's Robot Pairs labels on the train
and dev folds only, ON read as the paper defines it (ON or IN). The best candidate by the mean
of IN and ON agreement over train+dev pairs is chosen, if it agrees on at least MIN_GAIN more
pair-relations than the first candidate (the incumbent), else the incumbent; the test fold's
agreement is computed for the chosen setting alone, after the choice, and reported, never
used.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import TypedDict

from inon.data import RobotPair
from inon.sim.agreement import compare, outcome_labels
from inon.sim.errors import SimError
from inon.sim.runner import SimConfig, simulate_outcomes
from inon.sim.scene import DropSettings
from inon.sim.settings import prior_settings

CHOICE_FOLDS = ("train", "dev")
CHOICE_READING = "paper"
# One pair of ~500 pair-relations is within the noise of 3 drops a pair (a 3/3 turning 2/3):
# the incumbent (the first candidate) stays unless another agrees on at least 2 more.
MIN_GAIN = 2


@dataclass(frozen=True)
class Candidate:
    name: str
    changes: dict[str, float | bool | str]

    def settings(self, base: DropSettings) -> DropSettings:
        return replace(base, **self.changes)  # type: ignore[arg-type]


# The first group of candidates changes a base of a 3 cm release, leaning objects never IN,
# the catalog's turn and "inside" from 40% deep; they keep that base whatever the defaults.
_BASE_3CM = {
    "drop_gap_m": 0.03,
    "leaning_counts_in": False,
    "heavy_end_first": False,
    "in_depth_fraction": 0.4,
}


def _on_3cm_base(name: str, changes: dict[str, float | bool | str]) -> Candidate:
    return Candidate(name, {**_BASE_3CM, **changes})


# The second group changes one thing each on the defaults with "inside" from 40% deep.
_BASE_DEFAULTS: dict[str, float | bool | str] = {"in_depth_fraction": 0.4}


def _on_defaults(name: str, changes: dict[str, float | bool | str]) -> Candidate:
    return Candidate(name, {**_BASE_DEFAULTS, **changes})


# What the train and dev disagreements point at: the simulator keeps large objects balanced on
# small targets where the robot's fell off (a toy airplane, a chips can, a plate on a cup or a
# tuna can), so the candidates are more placement error, a harder, less even or more tilted
# release, and slipperier contacts.
CANDIDATES = (
    _on_3cm_base("as built", {"friction_scale": 1.0}),
    _on_3cm_base(
        "placement error x2",
        {"lateral_sigma_m": 0.008, "lateral_max_m": 0.03, "friction_scale": 1.0},
    ),
    _on_3cm_base(
        "release push x3",
        {"release_speed_sigma_mps": 0.045, "release_spin_sigma_rps": 0.9, "friction_scale": 1.0},
    ),
    _on_3cm_base("released 6 cm above", {"drop_gap_m": 0.06, "friction_scale": 1.0}),
    _on_3cm_base("friction x0.6", {"friction_scale": 0.6}),
    _on_3cm_base("grasp tilt 6 degrees", {"hold_tilt_sigma_deg": 6.0, "friction_scale": 1.0}),
    _on_3cm_base(
        "friction x0.6 + tilt 6 degrees", {"friction_scale": 0.6, "hold_tilt_sigma_deg": 6.0}
    ),
    _on_3cm_base(
        "placement x2 + push x3",
        {
            "lateral_sigma_m": 0.008,
            "lateral_max_m": 0.03,
            "release_speed_sigma_mps": 0.045,
            "release_spin_sigma_rps": 0.9,
            "friction_scale": 1.0,
        },
    ),
    # The operator places O_G by eye: the miss grows with O_G's size (a toy airplane, a
    # screwdriver or a chips can overhangs a small cup, pushing it off or tipping it).
    _on_3cm_base(
        "friction x0.6 + placement 5% of size",
        {"friction_scale": 0.6, "placement_error_per_m": 0.05},
    ),
    _on_3cm_base(
        "friction x0.6 + placement 10% of size",
        {"friction_scale": 0.6, "placement_error_per_m": 0.1},
    ),
    # Long objects (a spoon, a hammer, a mustard bottle) that the robot left leaning in a cup
    # tip the simulator's cups over: a heavier cup, or a lower release (less impact).
    _on_3cm_base(
        "friction x0.6 + cups twice as heavy",
        {"friction_scale": 0.6, "container_mass_scale": 2.0},
    ),
    _on_3cm_base(
        "friction x0.6 + released 1 cm above", {"friction_scale": 0.6, "drop_gap_m": 0.01}
    ),
    # From the train+dev disagreements: a spoon dropped handle-down into a cup leans on the
    # rim and tips the cup over (the catalog's cups weigh 20-40 g), where the robot's stayed;
    # a long object left leaning in a container, its upper end on the table, which the robot
    # labels IN; and a spoon turned end-on goes bowl-down (heavy end first). "leaning in +
    # 1 cm + heavy end first" is the default (`DropSettings`: .918 against .888 on train+dev).
    _on_3cm_base(
        "friction x0.6 + cups x4 as heavy",
        {"friction_scale": 0.6, "container_mass_scale": 4.0},
    ),
    _on_3cm_base(
        "friction x0.6 + leaning in counts IN",
        {"friction_scale": 0.6, "leaning_counts_in": True},
    ),
    _on_3cm_base(
        "friction x0.6 + cups x4 + leaning in",
        {"friction_scale": 0.6, "container_mass_scale": 4.0, "leaning_counts_in": True},
    ),
    _on_3cm_base(
        "friction x0.6 + leaning in + released 1 cm above",
        {"friction_scale": 0.6, "leaning_counts_in": True, "drop_gap_m": 0.01},
    ),
    _on_3cm_base(
        "friction x0.6 + leaning in + 1 cm + heavy end first",
        {
            "friction_scale": 0.6,
            "leaning_counts_in": True,
            "drop_gap_m": 0.01,
            "heavy_end_first": True,
        },
    ),
    _on_3cm_base(
        "friction x0.6 + leaning in + cups x2",
        {"friction_scale": 0.6, "leaning_counts_in": True, "container_mass_scale": 2.0},
    ),
    # On the defaults (the catalog's mustard bottle has a body with round ends, which fits the
    # 100 mm cup as the robot's did), from the train+dev disagreements and the robot's notes,
    # each change alone: "puts some strain on
    # the cup fixed to table" (048_hammer + 065-h_cups): the robot's cups were fixed to the
    # table, where the simulator's light cups tip or slide (and a hammer put in handle-down);
    # objects balanced on small targets where the robot's fell, and the reverse (placement
    # error, release height, bounce, friction); the operator turning an object to fit a
    # mouth; how deep "inside" is (a softball sitting in a cup's mouth is ON, not IN, for the
    # robot; a mug wedged two fifths deep is IN).
    _on_defaults("the defaults, inside from 40% deep", {}),
    _on_defaults("cups fixed to the table", {"fixed_targets": "containers"}),
    _on_defaults("every target fixed to the table", {"fixed_targets": "all"}),
    _on_defaults("cups fixed + end first", {"fixed_targets": "containers", "end_first": True}),
    _on_defaults("placement x1.5", {"lateral_sigma_m": 0.006, "lateral_max_m": 0.0225}),
    _on_defaults("placement x0.5", {"lateral_sigma_m": 0.002, "lateral_max_m": 0.0075}),
    _on_defaults("released 2 cm above", {"drop_gap_m": 0.02}),
    _on_defaults("released 0.5 cm above", {"drop_gap_m": 0.005}),
    _on_defaults("bounce x0.5", {"restitution_scale": 0.5}),
    _on_defaults("bounce x1.5", {"restitution_scale": 1.5}),
    _on_defaults("friction x0.8", {"friction_scale": 0.8}),
    _on_defaults("friction x0.5", {"friction_scale": 0.5}),
    _on_defaults("turned to fit at 97%", {"fit_margin": 0.97}),
    _on_defaults("inside from 30% deep", {"in_depth_fraction": 0.3}),
    _on_defaults("inside from 50% deep", {"in_depth_fraction": 0.5}),
)


def candidates_named(names: Sequence[str]) -> tuple[Candidate, ...]:
    """The candidates of these names, in CANDIDATES' order (all of them for no names)."""
    known = {c.name for c in CANDIDATES}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SimError(f"unknown candidate(s) {unknown}; choose from {sorted(known)}")
    return tuple(c for c in CANDIDATES if not names or c.name in names)


class AgreementJSON(TypedDict):
    """How many pairs the simulator agrees with the robot on, of how many."""

    agree: int
    pairs: int
    agreement: float


class ScoredCandidateJSON(TypedDict):
    name: str
    changes: dict[str, float | bool | str]
    train_dev: dict[str, AgreementJSON]  # per relation (and ON reading)
    score: float
    seconds: float


class TuningJSON(TypedDict):
    """What `tune` found (`inon sim tune` writes it)."""

    experiment: str
    chosen_on: list[str]
    on_reading: str
    score: str
    rule: str
    trials_per_pair: int
    seed: int
    base_settings: dict[str, object]
    candidates: list[ScoredCandidateJSON]
    chosen: str
    chosen_changes: dict[str, float | bool | str]
    test_of_chosen: dict[str, AgreementJSON] | None


def _agreement(
    robot: Sequence[RobotPair], settings: DropSettings, trials: int, seed: int, workers: int
) -> dict[str, AgreementJSON]:
    pairs = list(dict.fromkeys((p.grasped, p.target) for p in robot))
    config = SimConfig(trials=trials, seed=seed, render=False, settings=settings)
    outcomes = simulate_outcomes(pairs, config, workers=workers)
    report = compare(robot, {pair: outcome_labels(found) for pair, found in outcomes.items()})
    out: dict[str, AgreementJSON] = {}
    for relation, reading in (("in", None), ("on", CHOICE_READING), ("on", "labelled")):
        key = relation if reading is None else f"{relation}:{reading}"
        agree, total = report.rate(None, relation, reading)
        out[key] = {"agree": agree, "pairs": total, "agreement": agree / total if total else 0.0}
    return out


def tune(
    robot_pairs: Sequence[RobotPair],
    candidates: Sequence[Candidate] = CANDIDATES,
    *,
    trials: int = 3,
    seed: int = 0,
    base: DropSettings | None = None,
    workers: int = 1,
    on_candidate: Callable[[str], None] | None = None,
    test: bool = True,
    min_gain: int = MIN_GAIN,
) -> TuningJSON:
    """Score every candidate on train+dev, choose, then report the chosen one on test
    (`test` False: not even that, for a look at candidates before the final run). The first
    candidate is the incumbent: another replaces it only with at least `min_gain` more
    agreeing pair-relations (IN + ON) on train+dev; the best score wins among those."""
    base = base or prior_settings()
    choice_pairs = [p for p in robot_pairs if p.fold in CHOICE_FOLDS]
    scored: list[ScoredCandidateJSON] = []
    for candidate in candidates:
        start = time.perf_counter()
        found = _agreement(choice_pairs, candidate.settings(base), trials, seed, workers)
        score = (found["in"]["agreement"] + found[f"on:{CHOICE_READING}"]["agreement"]) / 2
        scored.append(
            {
                "name": candidate.name,
                "changes": candidate.changes,
                "train_dev": found,
                "score": score,
                "seconds": time.perf_counter() - start,
            }
        )
        if on_candidate is not None:
            on_candidate(candidate.name)

    def agreeing(entry: ScoredCandidateJSON) -> int:
        found = entry["train_dev"]
        return int(found["in"]["agree"] + found[f"on:{CHOICE_READING}"]["agree"])

    enough = [s for s in scored[1:] if agreeing(s) - agreeing(scored[0]) >= min_gain]
    best = max([scored[0], *enough], key=lambda s: s["score"])  # first on ties
    chosen = next(c for c in candidates if c.name == best["name"])
    test_pairs = [p for p in robot_pairs if p.fold == "test"]
    found_test = (
        _agreement(test_pairs, chosen.settings(base), trials, seed, workers) if test else None
    )
    return {
        "experiment": "sim_tuning",
        "chosen_on": list(CHOICE_FOLDS),
        "on_reading": CHOICE_READING,
        "score": "mean of IN and ON (paper's reading) agreement over train+dev Robot Pairs",
        "rule": f"the first candidate unless another agrees on at least {min_gain} more "
        "train+dev pair-relations (IN + ON); then the best score",
        "trials_per_pair": trials,
        "seed": seed,
        "base_settings": asdict(base),
        "candidates": scored,
        "chosen": best["name"],
        "chosen_changes": chosen.changes,
        "test_of_chosen": found_test,
    }
