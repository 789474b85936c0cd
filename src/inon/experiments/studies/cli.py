"""`inon experiment learning-curve`, `visibility`, `ego-diagnosis`, `ablation`, `robustness`
and `adaptation`: questions asked of the system beyond the paper's tables.

The studies (and with them torch and numpy) are imported inside the commands, so that
`inon experiment ... --help` stays quick (`tests/test_cli.py`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from inon._cli_util import err_console, progress_bar, reports_errors
from inon._io import write_text
from inon.choices import LabelSource, label_source
from inon.cli_options import DataRoot, ResultsOut, Workers
from inon.data import load_robot_pairs
from inon.experiments.engine.options import (
    Encoders,
    Epochs,
    Labels,
    Language,
    OnReadingOne,
    Relations,
    Seeds,
    SeedsPerRun,
    experiment_context,
    parse_relations,
    parse_sizes,
    run_stage,
    with_prior,
    write_table,
)
from inon.experiments.engine.results_writer import write_results
from inon.experiments.studies.adaptation_cli import adaptation_command
from inon.experiments.studies.robustness_cli import robustness_command
from inon.experiments.tables.ablation_table import ablation_markdown


@reports_errors
def learning_curve_command(
    pretrain: Annotated[
        Path, typer.Option("--pretrain", help="Large trial dataset to pretrain M_ego on.")
    ],
    finetune: Annotated[
        Path, typer.Option("--finetune", help="Smaller trial dataset to fine-tune on.")
    ],
    sizes: Annotated[
        str, typer.Option("--sizes", help="Numbers of fine-tuning train pairs, comma-separated.")
    ] = "10,25,50,100",
    pretrain_labels: Annotated[
        LabelSource,
        typer.Option(
            "--pretrain-labels",
            parser=label_source,
            help="'trials' (e.g. simulated physics) or 'robot'.",
        ),
    ] = "trials",
    finetune_labels: Annotated[
        LabelSource,
        typer.Option(
            "--finetune-labels",
            parser=label_source,
            help="'robot' (the robot's labels) or 'trials'.",
        ),
    ] = "robot",
    on_reading: OnReadingOne = "labelled",
    pretrain_pairs: Annotated[
        str,
        typer.Option(
            "--pretrain-pairs",
            help="'robot' (PRETRAIN's trials of the Robot Pairs) or 'dataset' (every pair "
            "PRETRAIN holds, e.g. a simulated All Pairs set, labelled by its trials).",
        ),
    ] = "robot",
    relation: Relations = None,
    out: ResultsOut = Path("results"),
    seeds: Seeds = 10,
    epochs: Epochs = 30,
    seeds_per_run: SeedsPerRun = None,
    joint: Annotated[
        bool,
        typer.Option(
            "--joint/--no-joint",
            help="Also train from scratch on PRETRAIN's train trials and the n pairs together.",
        ),
    ] = False,
    row: Annotated[
        str,
        typer.Option("--row", help="The model: 'Ego' (the paper's M_ego) or 'Ego att' (M_att)."),
    ] = "Ego",
    root: DataRoot = None,
) -> None:
    """Sim-to-real: pretrain the egocentric model on PRETRAIN, fine-tune it on n train pairs of
    FINETUNE for each n of --sizes, and write how the test accuracy (honest protocol) grows
    with n, beside the same model trained from scratch and the majority class
    (OUT/learning_curve.json). Resumable: each finished relation (and run of seeds) is kept
    in OUT/learning_curve.parts, and a rerun with the same inputs trains only what is
    missing."""
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.engine.stages import Setting
    from inon.experiments.studies.learning_curve import read_learning_curve
    from inon.experiments.studies.stages import CurveOptions, learning_curve_stage

    counts = parse_sizes(sizes)
    relations = parse_relations(relation)
    ctx = experiment_context(root)
    config = TrainConfig.first_seeds(seeds, epochs)
    stage = run_stage(
        lambda advance: learning_curve_stage(
            Setting(ctx, config, out),
            pretrain,
            finetune,
            CurveOptions(
                tuple(counts),
                pretrain_labels,
                finetune_labels,
                on_reading,
                pretrain_pairs,
                relations,
                seeds_per_run,
                joint,
                row,
            ),
            on_step=advance,
        ),
        "learning curve",
        len(relations) * (len(counts) + 1),
    )
    assert stage.output is not None
    path = stage.output
    result = read_learning_curve(path)
    majority = result.majority_class
    for point in result.points:
        rel = point.relation
        base = f", majority class {majority[rel]['test']:.3f}" if rel in majority else ""
        scratch, pretrained, both = point.scratch, point.pretrained, point.joint
        print(
            f"{rel.upper():<3} {point.pairs:>4} pairs, test (honest): "
            f"scratch {scratch.mean:.3f} ± {scratch.std:.3f}, "
            f"pretrained {pretrained.mean:.3f} ± {pretrained.std:.3f}"
            + ("" if both is None else f", joint {both.mean:.3f} ± {both.std:.3f}")
            + base
        )
    err_console.print(f"wrote {path}")


@reports_errors
def visibility_command(
    visibility: Annotated[
        Path, typer.Option("--visibility", help="Records of `inon sim visibility`.")
    ],
    trials: Annotated[
        Path, typer.Option("--trials", help="The trial dataset the same simulator wrote.")
    ],
    results: Annotated[
        Path | None,
        typer.Option("--results", help="robotpairs_ego.json: accuracy by visibility of --row."),
    ] = None,
    row: Annotated[list[str], typer.Option("--row", help="Result rows to break down.")] = [],  # noqa: B006
    out: ResultsOut = Path("results"),
    root: DataRoot = None,
) -> None:
    """What the camera can see: O_G's visibility by fold and outcome, the mask oracle, the
    ceiling the pair labels set, and (with --results) accuracy by visibility
    (OUT/visibility.json and .md)."""
    from inon.experiments.studies.visibility import render_markdown, visibility_report
    from inon.experiments.tables.egocentric import relabel_from_trials
    from inon.trials import TrialDataset

    robot = relabel_from_trials(TrialDataset.open(trials), load_robot_pairs(root))
    report = visibility_report(visibility, trials, robot, results, row)
    write_table(out, "visibility", report.to_json(), render_markdown(report))


@reports_errors
def ego_diagnosis_command(
    trials: Annotated[Path, typer.Option("--trials", help="Trial dataset (e.g. simulated).")],
    labels: Labels = "trials",
    row: Annotated[str, typer.Option("--row", help="The egocentric row to diagnose.")] = "Ego",
    sizes: Annotated[
        str, typer.Option("--sizes", help="Trials per train pair, comma-separated.")
    ] = "1,2,3,5",
    augment: Annotated[
        bool, typer.Option("--augment/--no-augment", help="Also try the augmentations.")
    ] = True,
    augment_at: Annotated[
        int | None,
        typer.Option(
            "--augment-at",
            help="Trials per pair the augmentations train on (default: the largest size).",
        ),
    ] = None,
    relation: Relations = None,
    balance_classes: Annotated[
        bool,
        typer.Option(
            "--balance-classes",
            help="Every setting trains with each class weighing alike in the loss (each "
            "train trial weighted n / (2 n_class)); not the paper's training.",
        ),
    ] = False,
    out: ResultsOut = Path("results"),
    seeds: Seeds = 3,
    epochs: Epochs = 30,
    seeds_per_run: SeedsPerRun = None,
    root: DataRoot = None,
) -> None:
    """Why an egocentric row does (not) learn: train/dev/test curves, a data-size curve and
    augmentation; the setting chosen on dev, its test (OUT/ego_diagnosis.json and .md).
    Sizes beyond a set's trials per pair need more simulated trials of the train pairs.
    Resumable: each finished setting (and run of seeds) is kept in OUT/ego_diagnosis.parts,
    and a rerun with the same inputs trains only what is missing."""
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.studies.ego_diagnosis import (
        DEFAULT_AUGMENTATIONS,
        render_markdown,
        run_ego_diagnosis,
    )

    counts = parse_sizes(sizes)
    relations = parse_relations(relation)
    ctx = experiment_context(root)
    config = TrainConfig.first_seeds(seeds, epochs)
    if balance_classes:
        from dataclasses import replace

        config = replace(config, balance_classes=True)
    with progress_bar() as progress:
        task = progress.add_task("settings", total=None)
        result = run_ego_diagnosis(
            trials,
            ctx=ctx,
            config=config,
            row_label=row,
            labels=labels,
            sizes=counts,
            relations=relations,
            augmentations=DEFAULT_AUGMENTATIONS if augment else (),
            augment_size=augment_at,
            on_step=lambda _: progress.advance(task),
            parts=out / "ego_diagnosis.parts",
            seeds_per_run=seeds_per_run,
        )
    write_table(out, "ego_diagnosis", result.to_json(), render_markdown(result))


@reports_errors
def ablation_command(
    out: ResultsOut = Path("results"),
    workers: Workers = 2,
    root: DataRoot = None,
    prior_drops: Annotated[
        int,
        typer.Option(
            "--prior-drops",
            min=1,
            help="Physics prior P: drops per All Pairs pair (3 per Robot Pair; cached).",
        ),
    ] = 1,
    candidate: Annotated[
        str | None,
        typer.Option(
            "--candidate",
            help="The physics prior under this `inon sim tune` candidate's drop settings "
            "(default: the simulator's defaults); cached apart.",
        ),
    ] = None,
    language: Language = "glove-6b-50d",
    select: Annotated[
        list[str] | None,
        typer.Option(
            "--select",
            help="Where each row's penalty and weighting are chosen (repeatable): 'dev' (fit "
            "on train, choose on dev: the honest protocol) or 'cv' (5-fold cross-validation "
            "over train+dev grouped by object, then fit on train+dev; rows named '... cv'). "
            "Default: dev.",
        ),
    ] = None,
) -> None:
    """What G, P, vote shares, the paper's reading of ON and a correction of P add, in rows
    with nothing seeded: logistic regressions on G alone, P alone, G+P, and P's logit
    corrected by G or by L+V+G (penalty and weighting chosen on dev, or by cross-validation
    with --select cv), Robot Pairs under both readings, All Pairs with labels and with vote
    shares. Writes OUT/ablation.json and .md (or OUT/ablation-CANDIDATE.json with
    --candidate, OUT/ablation-LANGUAGE.json with another --language for the L+V+G+P rows);
    not part of `inon reproduce`."""
    from inon.experiments.engine.physics_prior import PriorConfig
    from inon.experiments.engine.selection import check_selection
    from inon.experiments.studies.ablation import ABLATION_NAME, ablation_records
    from inon.sim.settings import prior_settings
    from inon.sim.tuning import candidates_named

    selections = tuple(check_selection(v) for v in dict.fromkeys(select or ["dev"]))
    ctx = experiment_context(root, Encoders(language=language))
    settings = prior_settings()
    name = ABLATION_NAME
    if language != "glove-6b-50d":  # the embeddings of the L+V+G+P rows
        name += "-" + "".join(c if c.isalnum() else "_" for c in language)
    if candidate is not None:
        settings = candidates_named([candidate])[0].settings(settings)
        name += "-" + "".join(c if c.isalnum() else "_" for c in candidate).strip("_")
    prior_config = PriorConfig(drops=prior_drops, settings=settings)
    ctx = with_prior(ctx, prior_config, workers)
    records = ablation_records(ctx, selections)
    command = "inon experiment ablation" + (
        "" if candidate is None else f' --candidate "{candidate}"'
    )
    if language != "glove-6b-50d":
        command += f" --language {language}"
    if selections != ("dev",):
        command += "".join(f" --select {v}" for v in selections)
    meta = ctx.metadata() | {
        "prior": prior_config.as_dict(),
        "candidate": candidate,
        "command": command,
        "selections": list(selections),
    }
    json_path, md_path = write_results(out, name, records, meta, "Ablation")
    write_text(md_path, ablation_markdown(records, command))
    print(md_path.read_text())
    err_console.print(f"wrote {json_path} and {md_path}")


def register(app: typer.Typer) -> None:
    """The studies' commands on the `inon experiment` group."""
    app.command("learning-curve")(learning_curve_command)
    app.command("visibility")(visibility_command)
    app.command("ego-diagnosis")(ego_diagnosis_command)
    app.command("ablation")(ablation_command)
    app.command("robustness")(robustness_command)
    app.command("adaptation")(adaptation_command)
