"""The paper's Table III: test pairs where the egocentric model and the egocentric + pretrained
object model disagree, each model at its best seed (highest dev accuracy), as the paper chose."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from inon.choices import RELATIONS
from inon.report.errors import ReportError
from inon.report.results_reader import Experiment

EGO_ROW = "Ego"
OBJECT_ROW = "Ego+L+V pre"


@dataclass(frozen=True)
class Disagreement:
    relation: str
    grasped: str
    target: str
    truth: int
    ego: int  # the egocentric model's prediction
    with_objects: int  # the egocentric + pretrained object model's


@dataclass(frozen=True)
class RelationDisagreements:
    relation: str
    ego_seed: int  # the seeds chosen (the run's own seed numbers)
    object_seed: int
    ego_dev: float  # their dev accuracies
    object_dev: float
    test_pairs: int
    items: list[Disagreement]


def best_seed(per_seed: Sequence[float]) -> int:
    """Index of the seed with the highest dev accuracy (the first one on a tie)."""
    return max(range(len(per_seed)), key=lambda i: (per_seed[i], -i))


def _test_predictions(
    experiment: Experiment, row: str, relation: str
) -> tuple[int, float, dict[tuple[str, str], tuple[int, int]]] | None:
    dev = experiment.record(row, relation, "dev")
    test = experiment.record(row, relation, "test")
    if dev is None or test is None or not test.predictions or test.pairs is None:
        return None
    per_seed = dev.honest.per_seed if dev.honest is not None else None
    if not per_seed:
        raise ReportError(
            f"{row} {relation.upper()}: dev has no per-seed accuracy", experiment.path
        )
    seed = best_seed(per_seed)
    if seed >= len(test.predictions):
        raise ReportError(
            f"{row} {relation.upper()}: dev lists {len(per_seed)} seeds but "
            f"test has predictions for {len(test.predictions)}",
            experiment.path,
        )
    predictions = test.predictions[seed]
    by_pair = {(g, t): (label, p) for (g, t, label), p in zip(test.pairs, predictions, strict=True)}
    return seed, float(per_seed[seed]), by_pair


def find_disagreements(experiment: Experiment) -> list[RelationDisagreements]:
    """Per relation, the test pairs (in the file's order) where the two best seeds disagree;
    relations whose records lack per-pair predictions are left out."""
    seeds = experiment.meta.get("train_config", {}).get("seeds")

    def seed_number(index: int) -> int:
        return int(seeds[index]) if isinstance(seeds, list) and index < len(seeds) else index + 1

    out = []
    for relation in RELATIONS:
        ego = _test_predictions(experiment, EGO_ROW, relation)
        with_objects = _test_predictions(experiment, OBJECT_ROW, relation)
        if ego is None or with_objects is None:
            continue
        items = []
        for pair, (truth, ego_prediction) in ego[2].items():
            if pair not in with_objects[2]:
                continue
            object_prediction = with_objects[2][pair][1]
            if object_prediction != ego_prediction:
                items.append(
                    Disagreement(relation, *pair, truth, ego_prediction, object_prediction)
                )
        out.append(
            RelationDisagreements(
                relation,
                seed_number(ego[0]),
                seed_number(with_objects[0]),
                ego[1],
                with_objects[1],
                len(ego[2]),
                items,
            )
        )
    return out
