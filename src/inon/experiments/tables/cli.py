"""`inon experiment allpairs`, `robotpairs` and `robotpairs-no-ego`: the paper's tables.

The stages (and with them torch and numpy) are imported inside the commands, so that
`inon experiment ... --help` stays quick (`tests/test_cli.py`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import typer

from inon._cli_util import err_console, progress_bar, reports_errors
from inon.choices import LabelSource, label_source, parser
from inon.cli_options import DataRoot, Registry, option_group
from inon.data.readings import ON_READINGS
from inon.experiments.engine.options import (
    Encoders,
    Folds,
    JointWith,
    PriorDrops,
    Training,
    experiment_context,
    run_stage,
    show_table,
)
from inon.experiments.engine.spec import (
    EGO_GEOMETRY_ROWS,
    ROBOT_EGO_ROWS,
    ROBOT_NO_EGO_ROWS,
    TABLE_II_ROWS,
    Row,
)

if TYPE_CHECKING:
    from inon.experiments.engine.config import TrainConfig
    from inon.experiments.engine.context import ExperimentContext
    from inon.parallel import ExecutorConfig


# --table: the tables of `experiment robotpairs --trials`, by the paper's numbering.
TableName = Literal["all", "II", "A2"]
TABLE_NAMES: tuple[TableName, ...] = ("all", "II", "A2")
# --on-reading of `experiment robotpairs`: one reading, or both side by side (with --no-ego).
OnReadings = Literal["labelled", "paper", "both"]


@dataclass(frozen=True)
class PairOptions:
    """What the Robot Pairs tables' experiment context takes beyond the data and encoders: the
    physics prior's drops, your own folds and object registry; as an option group
    (`option_group`), --prior-drops, --folds, --registry."""

    prior_drops: PriorDrops = 1
    folds: Folds = None
    registry: Registry = None


def ensure_pretrained(
    ctx: ExperimentContext, config: TrainConfig, out: Path, workers: int | ExecutorConfig
) -> None:
    """All Pairs (Table A1, which saves the pretraining) unless it is there for the same
    settings."""
    from dataclasses import replace

    from inon.experiments.engine.pretraining import allpairs_rows
    from inon.experiments.engine.stages import Setting
    from inon.experiments.tables.stages import allpairs_stage

    skipped = f"using All Pairs pretraining in {out / 'pretrained'}"
    run_stage(
        lambda advance: replace(
            allpairs_stage(Setting(ctx, config, out, workers), advance), skipped=skipped
        ),
        "All Pairs (pretraining)",
        2 * len(allpairs_rows(ctx)),
        resume=True,
    )


@reports_errors
@option_group("training", Training)
@option_group("encoders", Encoders)
def allpairs_command(
    training: Training = Training(),
    root: DataRoot = None,
    encoders: Encoders = Encoders(),
    prior_drops: PriorDrops = 1,
) -> None:
    """Table A1: object data alone (language, vision, both; MC and random) on All Pairs, dev
    and test, under the paper's protocol and the honest one. Saves the object layers as All
    Pairs pretraining for the "pre" models (OUT/pretrained/)."""
    from inon.experiments.engine.pretraining import allpairs_rows
    from inon.experiments.engine.stages import Setting
    from inon.experiments.tables.stages import allpairs_stage

    where = training.where()
    ctx = experiment_context(root, encoders, prior_drops, where)
    setting = Setting(ctx, training.config(), training.out, where)
    stage = run_stage(
        lambda advance: allpairs_stage(setting, advance),
        "All Pairs",
        2 * len(allpairs_rows(ctx)),
    )
    show_table(stage)


@reports_errors
@option_group("training", Training)
@option_group("encoders", Encoders)
@option_group("pairs", PairOptions)
def robotpairs_command(
    no_ego: Annotated[
        bool,
        typer.Option(
            "--no-ego",
            hidden=True,
            help="The rows without egocentric input: `inon experiment robotpairs-no-ego`.",
        ),
    ] = False,
    trials: Annotated[
        Path | None, typer.Option("--trials", help="Trial dataset (simulated or ingested).")
    ] = None,
    labels: Annotated[
        LabelSource,
        typer.Option(
            "--labels",
            parser=label_source,
            help="With --trials: 'robot' (the real robot's pair labels, as the paper) or "
            "'trials' (each trial its own label, e.g. the simulator's physics; a pair the "
            "majority of its trials', as its prediction is their majority vote).",
        ),
    ] = "robot",
    table: Annotated[
        TableName,
        typer.Option(
            "--table",
            parser=parser(TABLE_NAMES),
            help="With --trials: 'all' (Table II and A2), 'II' or 'A2' (the paper's numbering).",
        ),
    ] = "all",
    row: Annotated[
        list[str],
        typer.Option(
            "--row",
            help="With --trials: only these rows (e.g. 'Ego', 'Ego att'; also the rows with "
            "geometry, 'Ego+L+V+G' and 'Ego+L+V+G pre', which no table runs by default).",
        ),
    ] = [],  # noqa: B006
    train_accuracy: Annotated[
        bool,
        typer.Option(
            "--train-accuracy",
            help="With --trials: evaluate the egocentric rows on train too and record it "
            "(the paper's footnote; about a third more time).",
        ),
    ] = False,
    on_reading: Annotated[
        OnReadings | None,
        typer.Option(
            "--on-reading",
            parser=parser(("labelled", "paper", "both")),
            help="How the robot's ON labels are read: 'labelled' (the files as they are) or "
            "'paper' (ON := ON or IN); one reading (both side by side: "
            "`inon experiment robotpairs-no-ego`).",
        ),
    ] = None,
    augment: Annotated[
        str,
        typer.Option(
            "--augment",
            help="With --trials: train the egocentric rows on augmented scans, 'none' (the "
            "paper's) or comma-separated 'flip', 'shift=N' (cells), 'jitter=SIGMA' "
            "(see `inon experiment ego-diagnosis`).",
        ),
    ] = "none",
    balance_classes: Annotated[
        bool,
        typer.Option(
            "--balance-classes",
            help="With --trials: every row of the run trains with each class weighing alike "
            "in the loss (each train trial weighted n / (2 n_class)); not the paper's training "
            "(M_att's ON trains so by default).",
        ),
    ] = False,
    joint_with: JointWith = None,
    training: Training = Training(),
    root: DataRoot = None,
    encoders: Encoders = Encoders(),
    pairs: PairOptions = PairOptions(),
) -> None:
    """Table II and all twelve rows of Table A2 from the RGB-D trials of --trials DATASET, on
    the robot's labels (or the trials' own, --labels trials). --folds FILE: the same tables
    on your own object-disjoint folds and your trials' labels. The rows without egocentric
    input alone are `inon experiment robotpairs-no-ego` (here also as --no-ego)."""
    from dataclasses import replace

    from inon.experiments.engine.stages import Setting, run_stages
    from inon.experiments.tables.egocentric import EGO_TABLE_ROWS
    from inon.experiments.tables.stages import robot_ego_stage
    from inon.train.augment import Augmentation

    tables: dict[TableName, tuple[Row, ...]] = {
        "all": EGO_TABLE_ROWS,
        "II": TABLE_II_ROWS,
        "A2": (*ROBOT_NO_EGO_ROWS, *ROBOT_EGO_ROWS),
    }
    rows = tables[table]
    if row:
        known = {r.label: r for r in (*EGO_TABLE_ROWS, *EGO_GEOMETRY_ROWS)}
        unknown = [label for label in row if label not in known]
        if unknown:
            err_console.print(f"error: unknown --row {unknown}; choose from {', '.join(known)}")
            raise typer.Exit(code=2)
        rows = tuple(known[label] for label in row)
    if no_ego == (trials is not None) and not (no_ego and pairs.folds is not None):
        err_console.print(
            "error: give exactly one of --no-ego or --trials DATASET (the rows without "
            "egocentric input: `inon experiment robotpairs-no-ego`)"
        )
        raise typer.Exit(code=2)
    try:
        augmentation = Augmentation.parse(augment)
    except ValueError as error:
        err_console.print(f"error: --augment: {error}")
        raise typer.Exit(code=2) from None
    if no_ego:
        for given, option, why in (
            (augmentation.active, "--augment", "it changes the egocentric rows"),
            (balance_classes, "--balance-classes", "it trains the trials' rows"),
            (joint_with is not None, "--joint-with", "it trains the egocentric rows"),
        ):
            if given:
                err_console.print(
                    f"error: {option} needs --trials ({why}; `inon experiment "
                    "robotpairs-no-ego` has none)"
                )
                raise typer.Exit(code=2)
        no_ego_table(training, root, encoders, pairs, trials, on_reading)
        return
    assert trials is not None  # not --no-ego: checked above
    reading = on_reading or "labelled"
    if reading == "both":
        err_console.print(
            "error: --on-reading both is `inon experiment robotpairs-no-ego`'s (with --trials: "
            "one reading)"
        )
        raise typer.Exit(code=2)
    where = training.where()
    ctx = experiment_context(root, encoders, 0, where, pairs.registry, trials, pairs.folds)
    paper = training.config()
    config = replace(
        paper,
        augmentation=augmentation if augmentation.active else None,
        balance_classes=balance_classes,
    )
    setting = Setting(ctx, config, training.out, where)
    # All Pairs pretraining only when a row starts from it; it has no egocentric input, so it
    # is trained (and found again) without augmentation.
    if any(r.pretrained for r in rows):
        ensure_pretrained(ctx, paper, training.out, where)
    with progress_bar() as progress:
        features = progress.add_task("trial features", total=None)
        task = progress.add_task("Robot Pairs, egocentric", total=2 * len(rows))
        stage = robot_ego_stage(
            setting,
            trials,
            labels,
            rows=rows,
            on_reading=reading,
            on_trial=lambda _: progress.advance(features),
            on_row=lambda _: progress.advance(task),
            train_accuracy=train_accuracy,
            joint_with=joint_with,
        )
        run_stages([stage], err_console.print, resume=False)
    show_table(stage)


def no_ego_table(
    training: Training,
    root: Path | None,
    encoders: Encoders,
    pairs: PairOptions,
    trials: Path | None,
    on_reading: OnReadings | None,
) -> None:
    """Table A2's rows without egocentric input (ON under `on_reading`, default both
    readings side by side), after the All Pairs pretraining they start from."""
    from inon.experiments.engine.stages import Setting
    from inon.experiments.tables.objectdata_jobs import robot_rows
    from inon.experiments.tables.stages import robot_no_ego_stage

    reading = on_reading or "both"
    readings = ON_READINGS if reading == "both" else (reading,)
    where = training.where()
    ctx = experiment_context(
        root, encoders, pairs.prior_drops, where, pairs.registry, trials, pairs.folds
    )
    config = training.config()
    setting = Setting(ctx, config, training.out, where)
    ensure_pretrained(ctx, config, training.out, where)
    stage = run_stage(
        lambda advance: robot_no_ego_stage(setting, advance, readings),
        "Robot Pairs, no ego",
        (1 + len(readings)) * len(robot_rows(ctx)),
    )
    show_table(stage)


@reports_errors
@option_group("training", Training)
@option_group("encoders", Encoders)
@option_group("pairs", PairOptions)
def robotpairs_no_ego_command(
    on_reading: Annotated[
        OnReadings,
        typer.Option(
            "--on-reading",
            parser=parser(("labelled", "paper", "both")),
            help="How the robot's ON labels are read: 'labelled' (the files as they are), "
            "'paper' (ON := ON or IN) or 'both' side by side.",
        ),
    ] = "both",
    trials: Annotated[
        Path | None,
        typer.Option(
            "--trials", help="With --folds: the trial dataset whose trials label the folds' pairs."
        ),
    ] = None,
    training: Training = Training(),
    root: DataRoot = None,
    encoders: Encoders = Encoders(),
    pairs: PairOptions = PairOptions(),
) -> None:
    """Robot Pairs on the robot's labels, the rows without egocentric input: Table A2's six
    (L, L pre, V, V pre, L+V, L+V pre), the geometry, physics-prior and soft-vote rows, the
    rows that need no training, plus MC and random. --folds FILE --trials DATASET: on your
    own object-disjoint folds' pairs and your trials' labels, the physics prior P's among
    them."""
    if trials is not None and pairs.folds is None:
        err_console.print(
            "error: --trials needs --folds here (the egocentric tables: `inon experiment "
            "robotpairs --trials DATASET`)"
        )
        raise typer.Exit(code=2)
    no_ego_table(training, root, encoders, pairs, trials, on_reading)


def register(app: typer.Typer) -> None:
    """The tables' commands on the `inon experiment` group."""
    app.command("allpairs")(allpairs_command)
    app.command("robotpairs")(robotpairs_command)
    app.command("robotpairs-no-ego")(robotpairs_no_ego_command)
