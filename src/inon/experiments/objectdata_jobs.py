"""The object-data tables as parallel jobs, and the All Pairs pretraining they depend on."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from inon.experiments.context import ExperimentContext
from inon.experiments.objectdata import (
    RELATIONS,
    TrainConfig,
    allpairs_baselines,
    allpairs_row,
    pretrained_path,
    robot_baselines,
    robot_no_ego_row,
)
from inon.experiments.runner import Job, run_jobs
from inon.experiments.spec import ALLPAIRS_ROWS, ROBOT_NO_EGO_ROWS
from inon.models.checkpoint import CheckpointError, load_checkpoint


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
            allpairs_row,
            (ctx.embeddings, ctx.all_pairs, relation, row, config, pretrained_dir, meta),
        )
        for relation in RELATIONS
        for row in ALLPAIRS_ROWS
    ]
    # The ON rows have 3x the pairs: start them first so both workers finish together.
    jobs.sort(key=lambda job: " ON " not in job.name)
    return run_jobs(jobs, workers, on_done) + allpairs_baselines(ctx.all_pairs, config)


def pretrained_ready(ctx: ExperimentContext, config: TrainConfig, pretrained_dir: Path) -> bool:
    """True when every All Pairs checkpoint exists for these encoders, seeds and epochs."""
    for relation in RELATIONS:
        for row in ALLPAIRS_ROWS:
            try:
                _, meta = load_checkpoint(
                    pretrained_path(pretrained_dir, relation, row),
                    expect={"encoders": ctx.embeddings.encoders},
                )
            except CheckpointError:
                return False
            if meta.get("train_config") != config.as_dict():
                return False
    return True


def run_robot_no_ego_table(
    ctx: ExperimentContext,
    config: TrainConfig,
    pretrained_dir: Path,
    workers: int = 1,
    on_done: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Table A2's rows without egocentric input (pretraining must be ready)."""
    jobs = [
        Job(
            f"Robot Pairs {relation.upper()} {row.label}",
            robot_no_ego_row,
            (ctx.embeddings, ctx.robot_pairs, relation, row, config, pretrained_dir),
        )
        for relation in RELATIONS
        for row in ROBOT_NO_EGO_ROWS
    ]
    return run_jobs(jobs, workers, on_done) + robot_baselines(ctx.robot_pairs, config)
