"""`inon experiment ...`: the paper's tables, written as JSON and markdown.

The stages (and with them torch and numpy) are imported inside the commands, so that
`inon experiment ... --help` stays quick (`tests/test_cli_imports.py`).
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal, cast

import typer

from inon._cli_util import (
    err_console,
    executor_config,
    progress_bar,
    reports_errors,
)
from inon._io import write_json, write_text
from inon.choices import (
    CROPS,
    DEFAULT_CROP,
    RELATIONS,
    Crop,
    LabelSource,
    Locations,
    Relation,
    label_source,
    locations_source,
    parser,
    photo_crop,
)
from inon.cli_options import (
    DataRoot,
    Executor,
    RayAddress,
    Registry,
    ResultsOut,
    Workers,
    option_group,
)
from inon.data.readings import ON_READINGS, OnReading
from inon.experiments.adaptation_cli import adaptation_command
from inon.experiments.errors import ExperimentError
from inon.experiments.robustness_cli import robustness_command

if TYPE_CHECKING:
    from inon.experiments.config import TrainConfig
    from inon.experiments.context import ExperimentContext
    from inon.experiments.spec import Row
    from inon.experiments.stages import Stage
    from inon.parallel import ExecutorConfig
    from inon.sim.prior import PriorConfig

app = typer.Typer(help="Run the paper's experiments (Tables I, A1, A2).", no_args_is_help=True)
app.command("robustness")(robustness_command)
app.command("adaptation")(adaptation_command)

Seeds = Annotated[int, typer.Option("--seeds", min=1, help="Seeds 1..N (the paper: 10).")]
Epochs = Annotated[int, typer.Option("--epochs", min=1, help="Epochs per run (the paper: 30).")]
SeedsPerRun = Annotated[
    int | None,
    typer.Option(
        "--seeds-per-run",
        min=1,
        help="Train the seeds in runs of this many, each kept when it ends (default: all in "
        "one run, the fastest; a seed's result depends on the run it is trained in).",
    ),
]
Vision = Annotated[
    str, typer.Option("--vision", help="Vision encoder: efficientnet-lite0 or resnet152.")
]
VisionWeights = Annotated[
    Path | None, typer.Option("--vision-weights", help="ResNet-152 torchvision weights file.")
]
PhotoCrop = Annotated[
    Crop, typer.Option("--crop", parser=photo_crop, help=f"Photo crop: {', '.join(CROPS)}.")
]
Language = Annotated[
    str, typer.Option("--language", help="Language encoder: glove-6b-50d, glove-file, minilm.")
]
GloveFile = Annotated[Path | None, typer.Option("--glove-file", help="GloVe text file.")]
Folds = Annotated[
    Path | None,
    typer.Option(
        "--folds",
        help="With --trials: your folds file (`inon trials split`) in place of the paper's "
        "Robot Pairs; each pair labelled from its trials.",
    ),
]
PriorDrops = Annotated[
    int,
    typer.Option(
        "--prior-drops",
        min=0,
        help="Physics prior P: simulated drops per All Pairs pair (3 per Robot Pair; physics "
        "only, cached); 0 leaves the "
        "prior rows out.",
    ),
]
OnReadingOne = Annotated[
    OnReading,
    typer.Option(
        "--on-reading",
        parser=parser(ON_READINGS),
        help="How the robot's ON labels are read: 'labelled' (the files as they are, the "
        "paper's tables) or 'paper' (ON := ON or IN, the paper's definition of ON).",
    ),
]


# --table: the tables of `experiment robotpairs --trials`, by the paper's numbering.
TableName = Literal["all", "II", "A2"]
TABLE_NAMES: tuple[TableName, ...] = ("all", "II", "A2")
# --on-reading of `experiment robotpairs`: one reading, or both side by side (with --no-ego).
OnReadings = Literal["labelled", "paper", "both"]


@dataclass(frozen=True)
class Encoders:
    """The object encoders a command embeds the objects with (default: the paper's); as an
    option group (`option_group`), --vision, --vision-weights, --crop, --language and
    --glove-file."""

    vision: Vision = "efficientnet-lite0"
    vision_weights: VisionWeights = None
    crop: PhotoCrop = DEFAULT_CROP
    language: Language = "glove-6b-50d"
    glove_file: GloveFile = None


@dataclass(frozen=True)
class Training:
    """Where a table's results go and how its rows train, on which executor: as an option
    group (`option_group`), --out, --seeds, --epochs, --workers, --executor, --ray-address."""

    out: ResultsOut = Path("results")
    seeds: Seeds = 10
    epochs: Epochs = 30
    workers: Workers = 2
    executor: Executor = "local"
    ray_address: RayAddress = None

    def config(self) -> TrainConfig:
        """Seeds 1..N, the epochs, the paper's other settings."""
        from inon.experiments.config import TrainConfig

        return TrainConfig.first_seeds(self.seeds, self.epochs)

    def where(self) -> ExecutorConfig:
        return executor_config(self.executor, self.workers, self.ray_address)


def _context(
    root: Path | None,
    encoders: Encoders = Encoders(),
    prior_drops: int = 0,
    workers: int | ExecutorConfig = 1,
    registry: Path | None = None,
    trials: Path | None = None,
    folds: Path | None = None,
) -> ExperimentContext:
    """The data and embeddings (registered objects included); with `folds`, the user's folds
    in place of the paper's Robot Pairs; with `prior_drops`, the physics prior of the pairs in
    use (the folds' pairs, registered objects with geometry included)."""
    from inon.experiments.context import prepare, with_folds
    from inon.objects import ObjectRegistry

    objects = ObjectRegistry.open(registry)
    if folds is not None and trials is None:
        raise ExperimentError("--folds needs --trials: the folds' pairs take their trials' labels")
    with progress_bar() as progress:
        task = progress.add_task("encoding objects", total=90 + len(objects))
        ctx = prepare(
            root,
            vision=encoders.vision,
            vision_weights=encoders.vision_weights,
            crop=encoders.crop,
            language=encoders.language,
            glove_file=encoders.glove_file,
            on_object=lambda _: progress.advance(task),
            registry=objects,
            on_left_out=lambda line: progress.console.print(
                f"note: {line}", highlight=False, markup=False
            ),
        )
    if folds is not None and trials is not None:
        ctx = with_folds(ctx, trials, folds)
    if prior_drops == 0:
        return ctx
    from inon.sim.prior import PriorConfig

    return _with_prior(ctx, PriorConfig(drops=prior_drops), workers)


def _with_prior(
    ctx: ExperimentContext, config: PriorConfig, workers: int | ExecutorConfig
) -> ExperimentContext:
    """The context with the physics prior of its pairs (simulated once, cached), counted on a
    progress bar."""
    from inon.experiments.objectdata_jobs import ensure_prior

    with progress_bar() as progress:
        task = progress.add_task("physics prior (cached)", total=None)
        return ensure_prior(
            ctx,
            config,
            workers,
            progress=lambda n: progress.advance(task, n),
            on_total=lambda n: progress.update(task, total=n),
        )


def _sizes(text: str) -> list[int]:
    """--sizes: comma-separated integers, or a usage error."""
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        err_console.print(f"error: --sizes must be comma-separated integers, not {text!r}")
        raise typer.Exit(code=2) from None


def _write_table(out: Path, name: str, result: object, markdown: str) -> None:
    """OUT/NAME.json and its markdown twin OUT/NAME.md; the markdown printed."""
    write_json(out / f"{name}.json", result)
    write_text(out / f"{name}.md", markdown)
    print(markdown)
    err_console.print(f"wrote {out / f'{name}.json'} and {out / f'{name}.md'}")


Advance = Callable[[str], None]


def _run_stage(
    make: Callable[[Advance], Stage], label: str, total: int | None, *, resume: bool = False
) -> Stage:
    """Run the stage `make` builds around a progress bar's advance (with `resume`, not when
    its output is there for the same settings); the stages say what they do on stderr."""
    from inon.experiments.stages import run_stages

    with progress_bar() as progress:
        task = progress.add_task(label, total=total)
        stage = make(lambda _: progress.advance(task))
        run_stages([stage], err_console.print, resume=resume)
    return stage


def _ensure_pretrained(
    ctx: ExperimentContext, config: TrainConfig, out: Path, workers: int | ExecutorConfig
) -> None:
    """All Pairs (Table A1, which saves the pretraining) unless it is there for the same
    settings."""
    from dataclasses import replace

    from inon.experiments.pretraining import allpairs_rows
    from inon.experiments.stages import Setting, allpairs_stage

    skipped = f"using All Pairs pretraining in {out / 'pretrained'}"
    _run_stage(
        lambda advance: replace(
            allpairs_stage(Setting(ctx, config, out, workers), advance), skipped=skipped
        ),
        "All Pairs (pretraining)",
        2 * len(allpairs_rows(ctx)),
        resume=True,
    )


def _show(stage: Stage) -> None:
    """Print the table a stage wrote (its output's markdown twin) and say where it went."""
    assert stage.output is not None
    md_path = stage.output.with_suffix(".md")
    print(md_path.read_text())
    err_console.print(f"wrote {stage.output} and {md_path}")


@app.command("allpairs")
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
    from inon.experiments.pretraining import allpairs_rows
    from inon.experiments.stages import Setting, allpairs_stage

    where = training.where()
    ctx = _context(root, encoders, prior_drops, where)
    setting = Setting(ctx, training.config(), training.out, where)
    stage = _run_stage(
        lambda advance: allpairs_stage(setting, advance),
        "All Pairs",
        2 * len(allpairs_rows(ctx)),
    )
    _show(stage)


JointWith = Annotated[
    Path | None,
    typer.Option(
        "--joint-with",
        help="A second trial set (e.g. simulated pairs of the train fold's objects, docs/"
        "research/sim2sim-pretraining/allpairs-train-no-robot-pairs.csv) whose train trials, "
        "labelled by their own outcomes, the egocentric models train on beside the Robot "
        "Pairs' own; refused if any of its train pairs names a dev or test object. Dev and "
        "test stay the Robot Pairs'.",
    ),
]


@app.command("robotpairs")
@reports_errors
@option_group("training", Training)
@option_group("encoders", Encoders)
def robotpairs_command(
    no_ego: Annotated[
        bool, typer.Option("--no-ego", help="Only the rows without egocentric input.")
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
            help="How the robot's ON labels are read: 'labelled' (the files as they are), "
            "'paper' (ON := ON or IN) or 'both' side by side (default with --no-ego; with "
            "--trials one reading, default 'labelled').",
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
    prior_drops: PriorDrops = 1,
    folds: Folds = None,
    registry: Registry = None,
) -> None:
    """Robot Pairs on the robot's labels. --no-ego: Table A2's six rows without egocentric
    input (L, L pre, V, V pre, L+V, L+V pre) plus MC and random. --trials DATASET: Table II
    and all twelve rows of Table A2 from the dataset's RGB-D trials. --folds FILE (with
    --trials): the same tables on your own object-disjoint folds and your trials' labels
    (with --no-ego too: the rows without egocentric input, the physics prior P's among them,
    on the folds' pairs)."""
    from dataclasses import replace

    from inon.experiments.egocentric import EGO_TABLE_ROWS
    from inon.experiments.objectdata_jobs import robot_rows
    from inon.experiments.spec import (
        EGO_GEOMETRY_ROWS,
        ROBOT_EGO_ROWS,
        ROBOT_NO_EGO_ROWS,
        TABLE_II_ROWS,
    )
    from inon.experiments.stages import Setting, robot_ego_stage, robot_no_ego_stage, run_stages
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
    where = training.where()
    if no_ego == (trials is not None) and not (no_ego and folds is not None):
        err_console.print(
            "error: give exactly one of --no-ego or --trials DATASET (both only with --folds: "
            "the folds' pairs take their trials' labels)"
        )
        raise typer.Exit(code=2)
    try:
        augmentation = Augmentation.parse(augment)
    except ValueError as error:
        err_console.print(f"error: --augment: {error}")
        raise typer.Exit(code=2) from None
    if augmentation.active and no_ego:
        err_console.print("error: --augment needs --trials (it changes the egocentric rows)")
        raise typer.Exit(code=2)
    if balance_classes and no_ego:
        err_console.print("error: --balance-classes needs --trials (it trains the trials' rows)")
        raise typer.Exit(code=2)
    if joint_with is not None and no_ego:
        err_console.print("error: --joint-with needs --trials (it trains the egocentric rows)")
        raise typer.Exit(code=2)
    reading = on_reading or ("both" if no_ego else "labelled")
    if reading == "both" and not no_ego:
        err_console.print("error: --on-reading both needs --no-ego (with --trials: one reading)")
        raise typer.Exit(code=2)
    readings = ON_READINGS if reading == "both" else (reading,)
    ctx = _context(root, encoders, prior_drops if no_ego else 0, where, registry, trials, folds)
    paper = training.config()
    config = replace(
        paper,
        augmentation=augmentation if augmentation.active else None,
        balance_classes=balance_classes,
    )
    out = training.out
    setting = Setting(ctx, config, out, where)
    # All Pairs pretraining only when a row starts from it (every no-ego table has some); it
    # has no egocentric input, so it is trained (and found again) without augmentation.
    if no_ego or any(r.pretrained for r in rows):
        _ensure_pretrained(ctx, paper, out, where)
    if no_ego:
        stage = _run_stage(
            lambda advance: robot_no_ego_stage(setting, advance, readings),
            "Robot Pairs, no ego",
            (1 + len(readings)) * len(robot_rows(ctx)),
        )
        _show(stage)
        return
    assert trials is not None  # not --no-ego: checked above
    dataset = trials
    with progress_bar() as progress:
        features = progress.add_task("trial features", total=None)
        task = progress.add_task("Robot Pairs, egocentric", total=2 * len(rows))
        stage = robot_ego_stage(
            setting,
            dataset,
            labels,
            rows=rows,
            on_reading=reading,
            on_trial=lambda _: progress.advance(features),
            on_row=lambda _: progress.advance(task),
            train_accuracy=train_accuracy,
            joint_with=joint_with,
        )
        run_stages([stage], err_console.print, resume=False)
    _show(stage)


@app.command("train-model")
@reports_errors
def train_model_command(
    trials: Annotated[Path, typer.Option("--trials", help="Trial dataset to train on.")],
    model: Annotated[Path, typer.Option("--model", help="Folder to save the model in.")],
    row: Annotated[
        str, typer.Option("--row", help="Which model: Ego att, Ego, Ego+L+V, Ego+L+V pre, ...")
    ] = "Ego att",
    seed: Annotated[int, typer.Option("--seed", help="Training seed.")] = 1,
    labels: Annotated[
        LabelSource,
        typer.Option(
            "--labels", parser=label_source, help="'robot' (the robot's pair labels) or 'trials'."
        ),
    ] = "robot",
    on_reading: OnReadingOne = "labelled",
    out: Annotated[
        Path, typer.Option("--out", help="Results folder holding pretrained/ (for pre rows).")
    ] = Path("results"),
    epochs: Epochs = 30,
    root: DataRoot = None,
    folds: Folds = None,
    registry: Registry = None,
    joint_with: JointWith = None,
    locations: Annotated[
        Locations,
        typer.Option(
            "--locations",
            parser=locations_source,
            help="Where M_att looks in the trials it trains on: 'found' (O_T found in the pre "
            "scan) or 'given' (at each trial's recorded target location, its centre as a "
            "pixel: as `inon predict` reads a scan given the place the robot aimed at).",
        ),
    ] = "found",
    finetune_from: Annotated[
        str | None,
        typer.Option(
            "--finetune-from",
            metavar="MODEL",
            help="Start the egocentric models from MODEL's weights (a model folder, or "
            "'shipped': the detector shipped with inon) and print MODEL's figures on "
            "the dataset's dev and test folds before and the fine-tuned ones after.",
        ),
    ] = None,
) -> None:
    """Train the IN and ON models of one row on the train Robot Pairs of a trial dataset and
    save them (weights from the epoch with the best dev accuracy) for `inon predict`, with
    the object-data prior that answers with no scan. --folds: your folds' train pairs."""
    from inon.experiments.config import TrainConfig
    from inon.experiments.egocentric import train_predictor
    from inon.experiments.finetune import figure_lines, start_from
    from inon.experiments.pretraining import pretrained_ready

    start = None if finetune_from is None else start_from(finetune_from)
    ctx = _context(root, registry=registry, trials=trials, folds=folds)
    config = TrainConfig(seeds=(seed,), epochs=epochs)
    # A fine-tune starts a "pre" row's object layers from MODEL, not from All Pairs.
    pre = start is None and "pre" in row.split()
    if pre and not pretrained_ready(ctx, config, out / "pretrained"):
        _ensure_pretrained(ctx, config, out, 2)
    with progress_bar() as progress:
        task = progress.add_task(f"training {row}", total=None)
        summary = train_predictor(
            trials,
            model,
            ctx=ctx,
            row_label=row,
            seed=seed,
            config=config,
            pretrained_dir=out / "pretrained",
            labels=labels,
            on_reading=on_reading,
            on_epoch=lambda _: progress.advance(task),
            joint_with=joint_with,
            locations=locations,
            command=_train_model_command_line(
                trials,
                model,
                row,
                seed,
                labels,
                on_reading,
                out,
                epochs,
                root,
                folds,
                registry,
                joint_with,
                locations,
            )
            + ("" if start is None else f" --finetune-from {shlex.quote(start.source)}"),
            finetune_from=start,
        )
    # The full summary lists every Robot Pair the dataset lacks (hundreds for a small one) and
    # each calibration's abstention table: it goes to a file in the model folder (written
    # with it, `inon.modelfolder`); the printed one is the gist.
    saved = summary.to_json()
    print(_compact_json(_printed(saved)))
    err_console.print(
        f"full summary (every missing pair, abstention tables): {model / 'training_summary.json'}"
    )
    if summary.finetune is not None:
        for line in figure_lines(summary.finetune):
            err_console.print(line, highlight=False, markup=False)


def _train_model_command_line(
    trials: Path,
    model: Path,
    row: str,
    seed: int,
    labels: str,
    on_reading: str,
    out: Path,
    epochs: int,
    root: Path | None,
    folds: Path | None,
    registry: Path | None,
    joint_with: Path | None,
    locations: str = "found",
) -> str:
    """The `inon experiment train-model` command that trains this model again (for its
    card), every setting spelled out."""
    words = ["inon", "experiment", "train-model", "--trials", str(trials), "--model", str(model)]
    words += ["--row", row, "--seed", str(seed), "--labels", labels, "--epochs", str(epochs)]
    words += ["--on-reading", on_reading]
    if "pre" in row.split():
        words += ["--out", str(out)]
    if locations != "found":
        words += ["--locations", locations]
    for option, value in (
        ("--root", root),
        ("--folds", folds),
        ("--registry", registry),
        ("--joint-with", joint_with),
    ):
        if value is not None:
            words += [option, str(value)]
    return shlex.join(words)


# Left out of the printed summary (they stay in training_summary.json).
_FILE_ONLY_KEYS = frozenset({"abstention_test", "train_config"})


def _compact_json(value: object, indent: int = 0) -> str:
    """JSON with one line per innermost object or list (a coverage row, a temperature pair)."""
    pad = "  " * (indent + 1)
    if isinstance(value, dict) and any(isinstance(v, dict | list) for v in value.values()):
        items = [f"{pad}{json.dumps(k)}: {_compact_json(v, indent + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    if isinstance(value, list) and any(isinstance(v, dict | list) for v in value):
        items = [f"{pad}{_compact_json(v, indent + 1)}" for v in value]
        return "[\n" + ",\n".join(items) + "\n" + "  " * indent + "]"
    return json.dumps(value)


def _printed(value: object) -> object:
    """The summary with each "missing" list replaced by its length and the long tables
    (`_FILE_ONLY_KEYS`) left out."""
    if isinstance(value, dict):
        kept = {key: item for key, item in value.items() if key not in _FILE_ONLY_KEYS}
        return {
            key: len(item) if key == "missing" and isinstance(item, list) else _printed(item)
            for key, item in kept.items()
        }
    if isinstance(value, list):
        return [_printed(item) for item in value]
    return value


def _relations(given: list[str] | None) -> tuple[Relation, ...]:
    """--relation's values (default both), or a usage error."""
    relations = tuple(dict.fromkeys(given or RELATIONS))
    if any(r not in RELATIONS for r in relations):
        err_console.print(f"error: --relation must be 'in' or 'on', not {given!r}")
        raise typer.Exit(code=2)
    return cast("tuple[Relation, ...]", relations)


@app.command("learning-curve")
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
    relation: Annotated[
        list[str] | None,
        typer.Option("--relation", help="'in' and/or 'on' (repeatable; default both)."),
    ] = None,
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
    from inon.experiments.config import TrainConfig
    from inon.experiments.learning_curve import read_learning_curve
    from inon.experiments.stages import CurveOptions, Setting, learning_curve_stage

    counts = _sizes(sizes)
    relations = _relations(relation)
    ctx = _context(root)
    config = TrainConfig.first_seeds(seeds, epochs)
    stage = _run_stage(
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


@app.command("visibility")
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
    from inon.data import load_robot_pairs
    from inon.experiments.egocentric import relabel_from_trials
    from inon.experiments.visibility import render_markdown, visibility_report
    from inon.trials import TrialDataset

    robot = relabel_from_trials(TrialDataset.open(trials), load_robot_pairs(root))
    report = visibility_report(visibility, trials, robot, results, row)
    _write_table(out, "visibility", report.to_json(), render_markdown(report))


@app.command("ego-diagnosis")
@reports_errors
def ego_diagnosis_command(
    trials: Annotated[Path, typer.Option("--trials", help="Trial dataset (e.g. simulated).")],
    labels: Annotated[
        LabelSource,
        typer.Option(
            "--labels",
            parser=label_source,
            help="'trials' (each pair's from its trials) or 'robot'.",
        ),
    ] = "trials",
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
    relation: Annotated[
        list[str] | None,
        typer.Option("--relation", help="'in' and/or 'on' (repeatable; default both)."),
    ] = None,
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
    from inon.experiments.config import TrainConfig
    from inon.experiments.ego_diagnosis import (
        DEFAULT_AUGMENTATIONS,
        render_markdown,
        run_ego_diagnosis,
    )

    counts = _sizes(sizes)
    relations = _relations(relation)
    ctx = _context(root)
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
    _write_table(out, "ego_diagnosis", result.to_json(), render_markdown(result))


@app.command("ablation")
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
    from inon.experiments.ablation import ABLATION_NAME, ablation_records
    from inon.experiments.ablation_table import ablation_markdown
    from inon.experiments.results import write_results
    from inon.experiments.selection import check_selection
    from inon.sim.prior import PriorConfig, prior_settings
    from inon.sim.tuning import candidates_named

    selections = tuple(check_selection(v) for v in dict.fromkeys(select or ["dev"]))
    ctx = _context(root, Encoders(language=language))
    settings = prior_settings()
    name = ABLATION_NAME
    if language != "glove-6b-50d":  # the embeddings of the L+V+G+P rows
        name += "-" + "".join(c if c.isalnum() else "_" for c in language)
    if candidate is not None:
        settings = candidates_named([candidate])[0].settings(settings)
        name += "-" + "".join(c if c.isalnum() else "_" for c in candidate).strip("_")
    prior_config = PriorConfig(drops=prior_drops, settings=settings)
    ctx = _with_prior(ctx, prior_config, workers)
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
