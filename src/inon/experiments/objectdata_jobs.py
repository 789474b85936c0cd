"""The object-data tables as parallel jobs, and the All Pairs pretraining they depend on."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

from inon.choices import RELATIONS, Relation
from inon.data.pairs import RobotPairs
from inon.experiments.config import TrainConfig
from inon.experiments.context import ExperimentContext
from inon.experiments.objectdata import (
    allpairs_baselines,
    allpairs_row,
    robot_baselines,
    robot_no_ego_row,
)
from inon.experiments.runner import Job, run_jobs
from inon.experiments.spec import ALLPAIRS_ROWS, ROBOT_NO_EGO_ROWS, Row
from inon.features.objects import ObjectEmbeddings

# All Pairs has three times as many ON pairs as IN pairs: the ON rows start first, so that the
# workers finish together.
ALLPAIRS_COST = {"in": 1.0, "on": 3.0}


def run_allpairs_table(
    ctx: ExperimentContext,
    config: TrainConfig,
    pretrained_dir: Path,
    workers: int = 1,
    on_done: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Table A1; saves every row's per-seed object layers under `pretrained_dir` as it goes."""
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
            ),
            cost=ALLPAIRS_COST[relation],
        )
        for relation in RELATIONS
        for row in ALLPAIRS_ROWS
    ]
    return run_jobs(jobs, workers, on_done) + allpairs_baselines(ctx.all_pairs, config)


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
) -> list[Job]:
    """One job per relation and row of Table A2 without egocentric input, on `robot_pairs`
    (the robot's, or the pairs a trial dataset covers with the labels in use)."""
    return [
        Job(
            f"Robot Pairs {relation.upper()} {row.label}{suffix}",
            partial(robot_no_ego_row, emb, robot_pairs, relation, row, config, pretrained_dir),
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
    workers: int = 1,
    on_done: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Table A2's rows without egocentric input (pretraining must be ready)."""
    jobs = robot_no_ego_jobs(ctx.embeddings, ctx.robot_pairs, config, pretrained_dir)
    return run_jobs(jobs, workers, on_done) + robot_baselines(ctx.robot_pairs, config)
