"""All Pairs pretraining of the object layers: where each checkpoint lives, how it is saved
and loaded, and which All Pairs row pretrains a "pre" row.

Seed s of a "pre" model starts from the object layers of seed s's All Pairs model of the same
modalities, taken at its best All Pairs dev epoch (`allpairs_row` saves them as it runs).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from inon.choices import RELATIONS, Relation
from inon.experiments.engine.config import TrainConfig
from inon.experiments.engine.context import ExperimentContext
from inon.experiments.engine.errors import ExperimentError
from inon.experiments.engine.spec import ALLPAIRS_PHYSICAL_ROWS, ALLPAIRS_ROWS, Row
from inon.features.objects import ObjectEmbeddings
from inon.models.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from inon.train.protocol import SeedRuns

CHECKPOINT_KIND = "allpairs-pretrained-object-layers"


def _inputs(row: Row) -> tuple[bool, ...]:
    return (row.language, row.vision, row.geometry, row.prior, row.soft)


def pretraining_row(row: Row) -> Row:
    """The All Pairs row whose layers pretrain `row` (same inputs, and soft crowd targets for
    a soft "pre" row)."""
    for candidate in (*ALLPAIRS_ROWS, *ALLPAIRS_PHYSICAL_ROWS):
        if _inputs(candidate) == _inputs(row):
            return candidate
    raise ExperimentError(f"no All Pairs row has the modalities of {row.label}")


def pretrained_path(directory: Path, relation: Relation, row: Row) -> Path:
    """The checkpoint of All Pairs row `row` (its own label, not a "pre" row's)."""
    name = row.label.replace("+", "").replace(" ", "-")
    return directory / f"allpairs-{relation}-{name}.safetensors"


def save_pretrained(
    path: Path,
    runs: SeedRuns,
    row: Row,
    relation: Relation,
    emb: ObjectEmbeddings,
    metadata: dict[str, object],
) -> None:
    """The object layers (`encoder.*`) of every seed at its best All Pairs dev epoch."""
    state = {}
    for seed, history in zip(runs.seeds, runs.histories, strict=True):
        if history.best_state is None:
            raise ExperimentError(f"All Pairs {row.label} kept no state for seed {seed}", path)
        for key, value in history.best_state.items():
            if key.startswith("encoder."):
                state[f"seed{seed}.{key}"] = value
    meta = metadata | {
        "kind": CHECKPOINT_KIND,
        "relation": relation,
        "row": row.label,
        "seeds": runs.seeds,
        "best_epochs": [h.best_epoch for h in runs.histories],
        "encoders": emb.encoders,
    }
    save_checkpoint(path, state, meta)


def load_pretrained(path: Path, seed: int, emb: ObjectEmbeddings) -> dict[str, torch.Tensor]:
    """Seed `seed`'s pretrained object layers, named as in ObjectPairEncoder (no prefix)."""
    tensors, meta = load_checkpoint(path, expect={"encoders": emb.encoders})
    prefix = f"seed{seed}.encoder."
    state = {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}
    if not state:
        raise CheckpointError(
            f"no pretrained layers for seed {seed} (has {meta.get('seeds')})", path
        )
    return state


def pretraining_source(row: Row, relation: Relation, pretrained_dir: Path | None) -> Path | None:
    """The checkpoint a "pre" row starts from (None for the other rows)."""
    if not row.pretrained:
        return None
    if pretrained_dir is None:
        raise ExperimentError(f"row {row.label!r} needs All Pairs pretrained object layers")
    return pretrained_path(pretrained_dir, relation, pretraining_row(row))


def check_pretrained(
    rows: Sequence[Row], relations: Sequence[Relation], pretrained_dir: Path | None
) -> None:
    """A clear error now when a "pre" row's pretraining is missing (not after hours of rows)."""
    needed = [(relation, row) for relation in relations for row in rows if row.pretrained]
    if not needed:
        return
    if pretrained_dir is None:
        raise ExperimentError(
            "the 'pre' rows need All Pairs pretraining: run `inon experiment allpairs` and pass "
            "its pretrained/ folder"
        )
    for relation, row in needed:
        path = pretrained_path(pretrained_dir, relation, pretraining_row(row))
        if not path.is_file():
            raise ExperimentError(
                f"no All Pairs pretraining for {relation.upper()} {row.label} (run "
                "`inon experiment allpairs` first)",
                path,
            )


def allpairs_rows(ctx: ExperimentContext) -> tuple[Row, ...]:
    """Table A1's rows: the paper's, then the geometry / prior / soft-vote rows beyond it
    whose data the context holds (the prior once computed), unless it leaves them out."""
    if not ctx.physical_rows:
        return ALLPAIRS_ROWS
    return (*ALLPAIRS_ROWS, *(r for r in ALLPAIRS_PHYSICAL_ROWS if ctx.physical.has(r)))


def pretrained_ready(ctx: ExperimentContext, config: TrainConfig, directory: Path) -> bool:
    """True when every All Pairs checkpoint exists for these encoders, seeds and epochs (and
    the same geometry and physics prior for the rows that read them)."""
    wanted = ctx.metadata()
    for relation in RELATIONS:
        for row in allpairs_rows(ctx):
            try:
                _, meta = load_checkpoint(
                    pretrained_path(directory, relation, row),
                    expect={"encoders": ctx.embeddings.encoders},
                )
            except CheckpointError:
                return False
            if meta.get("train_config") != config.as_dict():
                return False
            if row.physical and meta.get("geometry") != wanted.get("geometry"):
                return False
            if row.prior and meta.get("physics_prior") != wanted.get("physics_prior"):
                return False
    return True
