"""The learning curve as a stage: pretrained on a simulated set, fine-tuned on n pairs."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path

from inon.choices import RELATIONS, LabelSource, Relation
from inon.data.readings import DEFAULT_ON_READING
from inon.experiments.engine.stages import Progress, Setting, Stage, document_stage
from inon.experiments.studies.learning_curve import DEFAULT_SIZES, run_learning_curve


@dataclass(frozen=True)
class CurveOptions:
    """How the learning curve pretrains and fine-tunes (`run_learning_curve`'s options);
    the defaults are `inon reproduce`'s."""

    sizes: tuple[int, ...] = DEFAULT_SIZES
    pretrain_labels: LabelSource = "trials"
    finetune_labels: LabelSource = "robot"
    on_reading: str = DEFAULT_ON_READING
    pretrain_pairs: str = "robot"
    relations: tuple[Relation, ...] = RELATIONS
    seeds_per_run: int | None = None  # None: every seed in one stacked run
    joint: bool = False  # also train on the pretraining set and the fine-tuning pairs together
    row: str = "Ego"  # the model: 'Ego' (M_ego) or 'Ego att' (M_att)


def learning_curve_stage(
    setting: Setting,
    simulated: Path,
    trials: Path,
    options: CurveOptions = CurveOptions(),
    *,
    needs: tuple[Stage, ...] = (),
    on_step: Progress | None = None,
) -> Stage:
    """M_ego pretrained on `simulated` (the pretraining set), fine-tuned on n pairs of the
    user's `trials` for each n of `options.sizes` (`needs`: the stages that make the
    pretraining set, run only when the curve is)."""
    inputs = setting.trials_inputs(trials, options.finetune_labels)
    if options != CurveOptions():
        # `inon reproduce`'s curve keeps its key; another curve is keyed on how it differs.
        # (An M_ego curve's key does not name its row: it keeps the key it had before rows.)
        named = {k: v for k, v in asdict(options).items() if k != "row" or v != "Ego"}
        inputs |= {"pretrain": str(simulated), "options": named}
    curve = partial(
        run_learning_curve,
        simulated,
        trials,
        ctx=setting.ctx,
        config=setting.config,
        on_step=on_step,
        parts=setting.out / "learning_curve.parts",
        **asdict(options),
    )
    return document_stage(
        "learning_curve",
        setting,
        inputs,
        lambda: curve().to_json(),  # written by the stage, which stamps its key
        title=f"learning curve: {options.row} pretrained on {simulated}, fine-tuned on {trials}",
        skipped="learning curve: already done",
        needs=needs,
    )
