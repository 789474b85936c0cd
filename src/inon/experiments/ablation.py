"""The ablation of the deterministic rows: what geometry G, the physics prior P, the crowd's
vote shares and the paper's reading of ON each add, with nothing seeded.

Every row is a logistic regression (`inon.experiments.linear`), its penalty and class weighting
chosen on dev, so each figure is one number and the whole table costs about a second of CPU
once the prior is cached: G alone, P alone and G+P, on Robot Pairs (IN; ON trained on the
labels as they are and on the paper's reading) and on All Pairs (trained on the rounded labels
and on the crowd's vote shares). The learned rows' ablation (L+V, +G, +P, soft) is in the
tables of `inon experiment allpairs` / `robotpairs` (and the README's figures block); this one
is not part of `inon reproduce`.
"""

from __future__ import annotations

from typing import Any

from inon.choices import FOLDS, RELATIONS
from inon.data.readings import read_on
from inon.experiments.context import ExperimentContext
from inon.experiments.linear import FEATURE_SETS, linear_records
from inon.experiments.objectdata import with_reading
from inon.experiments.objectdata_jobs import robot_columns

ABLATION_NAME = "ablation"


def ablation_records(ctx: ExperimentContext) -> list[dict[str, Any]]:
    """The linear rows of every feature set: Robot Pairs under both readings, All Pairs with
    labels and with vote shares (the context must hold geometry, the prior and the votes)."""
    records: list[dict[str, Any]] = []
    for relation, reading in robot_columns():
        robot_pairs = read_on(ctx.robot_pairs, reading)
        robot_folds = {f: robot_pairs.get(f, relation) for f in FOLDS}
        for features in FEATURE_SETS:
            found = linear_records(
                "robotpairs", ctx.physical, relation, robot_folds, features=features
            )
            records += with_reading(found, robot_pairs, relation)
    for relation in RELATIONS:
        all_folds = {f: ctx.all_pairs.get(f, relation) for f in FOLDS}
        for features in FEATURE_SETS:
            for soft in (False, True):
                records += linear_records(
                    "allpairs", ctx.physical, relation, all_folds, features=features, soft=soft
                )
    return records
