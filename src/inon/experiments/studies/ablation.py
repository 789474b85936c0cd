"""The ablation of the deterministic rows: what geometry G, the physics prior P, the crowd's
vote shares, the paper's reading of ON, a learned correction on top of P, and the selection
protocol each add, with nothing seeded.

Every row is a logistic regression (`inon.experiments.tables.linear`), its penalty and class
weighting chosen on dev (or, with `select` holding "cv", also by cross-validation over train+dev
grouped by object: the rows named "... cv"), so each figure is one number: G alone, P alone,
G+P, and the corrections of P's logit by G and by L+V+G, on Robot Pairs (IN; ON trained on the
labels as they are and on the paper's reading) and on All Pairs (trained on the rounded labels
and, for G, P and G+P chosen on dev, on the crowd's vote shares). The dev-chosen rows cost about
a second of CPU once the prior is cached; the cross-validated ones a few minutes (All Pairs'
fits). The learned rows' ablation (L+V, +G, +P, soft) is in the tables of `inon experiment
allpairs` / `robotpairs` (and the README's figures block); this one is not part of `inon
reproduce`."""

from __future__ import annotations

from collections.abc import Sequence

from inon.choices import FOLDS, RELATIONS, Fold
from inon.data.readings import read_on
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.selection import Selection, check_selection
from inon.experiments.tables.linear import (
    FEATURE_SETS,
    LinearRow,
    Pairs,
    extra_linear_records,
    linear_records,
)
from inon.experiments.tables.objectdata import with_reading
from inon.experiments.tables.objectdata_jobs import robot_columns
from inon.records import Record

ABLATION_NAME = "ablation"


def ablation_rows(selections: Sequence[Selection]) -> tuple[LinearRow, ...]:
    """The rows of the ablation, each under every selection in `selections`."""
    rows = [LinearRow(f) for f in FEATURE_SETS]
    rows += [LinearRow("G+P", correction=True), LinearRow("L+V+G+P", correction=True)]
    return tuple(
        LinearRow(r.features, r.correction, check_selection(s)) for s in selections for r in rows
    )


def ablation_records(
    ctx: ExperimentContext, selections: Sequence[Selection] = ("dev",)
) -> list[Record]:
    """The linear rows of every feature set: Robot Pairs under both readings, All Pairs with
    labels (and with vote shares for G, P, G+P chosen on dev); under each of `selections`
    (the context must hold geometry, the prior and the votes)."""
    if not selections:
        raise ExperimentError("at least one selection (dev, cv)")
    rows = ablation_rows(selections)
    records: list[Record] = []
    for relation, reading in robot_columns():
        robot_pairs = read_on(ctx.robot_pairs, reading)
        folds: dict[Fold, Pairs] = {f: robot_pairs.get(f, relation) for f in FOLDS}
        found = extra_linear_records(
            "robotpairs", ctx.physical, relation, folds, ctx.embeddings, rows
        )
        records += with_reading(found, robot_pairs, relation)
    for relation in RELATIONS:
        folds = {f: ctx.all_pairs.get(f, relation) for f in FOLDS}
        records += extra_linear_records(
            "allpairs", ctx.physical, relation, folds, ctx.embeddings, rows
        )
        if "dev" in selections:
            for features in FEATURE_SETS:
                records += linear_records(
                    "allpairs", ctx.physical, relation, folds, features=features, soft=True
                )
    return records
