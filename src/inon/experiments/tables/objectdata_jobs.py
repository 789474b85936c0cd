"""The object-data tables as parallel jobs, and the All Pairs pretraining they depend on."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path

from inon.choices import EVAL_FOLDS, FOLDS, RELATIONS, Fold, Relation
from inon.data.pairs import LabelledPair, RobotPair, RobotPairs
from inon.data.readings import ON_READINGS, check_reading, read_on
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.physical import PhysicalData
from inon.experiments.engine.pretraining import allpairs_rows
from inon.experiments.engine.runner import Job, run_jobs
from inon.experiments.engine.spec import ROBOT_NO_EGO_ROWS, ROBOT_PHYSICAL_ROWS, Row
from inon.experiments.tables.linear import extra_linear_records, linear_records
from inon.experiments.tables.objectdata import (
    allpairs_baselines,
    allpairs_row,
    robot_baselines,
    robot_no_ego_row,
    with_reading,
)
from inon.experiments.tables.people import people_records
from inon.experiments.tables.physics_row import physics_records
from inon.features.objects import ObjectEmbeddings
from inon.parallel import ExecutorConfig
from inon.records import Record

# All Pairs has three times as many ON pairs as IN pairs: the ON rows start first, so that the
# workers finish together.
ALLPAIRS_COST = {"in": 1.0, "on": 3.0}


def run_allpairs_table(
    ctx: ExperimentContext,
    config: TrainConfig,
    pretrained_dir: Path,
    workers: int | ExecutorConfig = 1,
    on_done: Callable[[str], None] | None = None,
) -> list[Record]:
    """Table A1; saves every row's per-seed object layers under `pretrained_dir` as it goes.
    With a physics prior in the context, also the "physics, no training" and "G+P linear"
    rows, and with the learned physical rows the other linear rows (`EXTRA_LINEAR_ROWS`:
    corrections of P, chosen on dev and by cross-validation)."""
    meta = ctx.metadata() | {"train_config": config.as_dict()}
    jobs = [
        Job(
            f"All Pairs {relation.upper()} {row.label}",
            partial(
                allpairs_row,
                ctx.embeddings,
                ctx.all_pairs,
                relation,
                row,
                config,
                pretrained_dir=pretrained_dir,
                metadata=meta,
                physical=ctx.physical,
            ),
            cost=ALLPAIRS_COST[relation],
        )
        for relation in RELATIONS
        for row in allpairs_rows(ctx)
    ]
    records = run_jobs(jobs, workers, on_done) + allpairs_baselines(ctx.all_pairs, config)
    if ctx.physical.prior is not None:
        for relation in RELATIONS:
            folds = {f: ctx.all_pairs.get(f, relation) for f in FOLDS}
            records += untrained_physical_records("allpairs", ctx, relation, folds)
    return records


def untrained_physical_records(
    table: str,
    ctx: ExperimentContext,
    relation: Relation,
    folds: Mapping[Fold, Sequence[LabelledPair]] | Mapping[Fold, Sequence[RobotPair]],
) -> list[Record]:
    """The rows on the context's physical data that need no training: "physics, no training"
    (with a physics prior), then "G+P linear" (with the geometry too) and, with the learned
    physical rows, the other linear rows (`EXTRA_LINEAR_ROWS`)."""
    prior = ctx.physical.prior
    if prior is None:
        return []
    records = physics_records(table, prior, relation, folds)
    if ctx.physical.geometry is not None:
        records += linear_records(table, ctx.physical, relation, folds)
        if ctx.physical_rows:
            records += extra_linear_records(table, ctx.physical, relation, folds, ctx.embeddings)
    return records


def robot_rows(ctx: ExperimentContext) -> tuple[Row, ...]:
    """Table A2's rows without egocentric input: the paper's six, then the physical rows
    whose data the context holds, unless it leaves them out."""
    if not ctx.physical_rows:
        return ROBOT_NO_EGO_ROWS
    return (*ROBOT_NO_EGO_ROWS, *(r for r in ROBOT_PHYSICAL_ROWS if ctx.physical.has(r)))


def robot_columns(on_readings: Sequence[str] = ON_READINGS) -> list[tuple[Relation, str]]:
    """(relation, reading) of a Robot Pairs table's columns: IN (the same under every
    reading, computed on the labels as they are), then ON under each reading."""
    if not on_readings:
        raise ExperimentError("at least one ON reading")
    columns: list[tuple[Relation, str]] = [("in", "labelled")]
    return columns + [("on", check_reading(r)) for r in on_readings]


def robot_no_ego_jobs(
    emb: ObjectEmbeddings,
    robot_pairs: RobotPairs,
    config: TrainConfig,
    pretrained_dir: Path | None,
    rows: Sequence[Row] = ROBOT_NO_EGO_ROWS,
    relations: Sequence[Relation] = RELATIONS,
    *,
    suffix: str = "",
    cost: float = 1.0,
    physical: PhysicalData | None = None,
) -> list[Job]:
    """One job per relation and row of Table A2 without egocentric input, on `robot_pairs`
    (the robot's, or the pairs a trial dataset covers with the labels in use)."""
    return [
        Job(
            f"Robot Pairs {relation.upper()} {row.label}{suffix}",
            partial(
                robot_no_ego_row,
                emb,
                robot_pairs,
                relation,
                row,
                config,
                pretrained_dir,
                physical=physical,
            ),
            cost=cost,
        )
        for relation in relations
        for row in rows
        if not row.ego
    ]


def run_robot_no_ego_table(
    ctx: ExperimentContext,
    config: TrainConfig,
    pretrained_dir: Path,
    workers: int | ExecutorConfig = 1,
    on_done: Callable[[str], None] | None = None,
    on_readings: Sequence[str] = ON_READINGS,
) -> list[Record]:
    """Table A2's rows without egocentric input (pretraining must be ready), IN once and ON
    under each of `on_readings` (`inon.data.readings`), side by side; with the baselines,
    the "physics, no training" and "G+P linear" rows (with a prior) and the "people" row."""
    jobs: list[Job] = []
    baselines: list[Record] = []
    for relation, reading in robot_columns(on_readings):
        robot_pairs = read_on(ctx.robot_pairs, reading)
        jobs += robot_no_ego_jobs(
            ctx.embeddings,
            robot_pairs,
            config,
            pretrained_dir,
            robot_rows(ctx),
            (relation,),
            suffix="" if relation == "in" else f" ({reading})",
            physical=ctx.physical,
        )
        baselines += robot_baselines(robot_pairs, config, (relation,))
        if ctx.physical.prior is not None:
            folds = {f: robot_pairs.get(f, relation) for f in FOLDS}
            found = untrained_physical_records("robotpairs", ctx, relation, folds)
            baselines += with_reading(found, robot_pairs, relation)
        if ctx.judgements:
            by_fold = {f: robot_pairs.get(f, relation) for f in EVAL_FOLDS}
            baselines += with_reading(
                people_records("robotpairs", ctx.judgements, by_fold, relation),
                robot_pairs,
                relation,
            )
    return run_jobs(jobs, workers, on_done) + baselines
